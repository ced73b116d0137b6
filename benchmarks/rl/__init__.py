"""For RL: the PPO baseline, the observation scales, the recording wrappers' cost and the RL-ready
walking configuration measured.

    python -m benchmarks.rl --help

Modules: baseline (PPO against PD and AFC-CA; python -m benchmarks.rl), obs_scales
(python -m benchmarks.rl.obs_scales), recording (python -m benchmarks.rl.recording), walk_rl
(python -m benchmarks.rl.walk_rl), walk_baselines (PPO and residual RL on the walking env:
python -m benchmarks.rl walk-ppo, walk-residual, walk-eval).
"""
