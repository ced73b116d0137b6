"""For RL: the PPO baseline, the observation scales and the recording wrappers' cost.

    python -m benchmarks.rl --help

Modules: baseline (PPO against PD and AFC-CA; python -m benchmarks.rl), obs_scales
(python -m benchmarks.rl.obs_scales), recording (python -m benchmarks.rl.recording).
"""
