"""Disturbance application: the axis torques and torso pushes of each copy's Disturbance.

A mixin of :class:`biped_env.pinned.core.BipedSim`: it turns a copy's disturbance at the current
time into its ``qfrc_applied`` rows (u = Aᵀ·d; a torso push as Jᵀ·F) and records the axis
torques in ``dist``. Batched paths give the same values: pulse trains when every copy has one
(:class:`~biped_env.world.disturbances.PulseBatch`, both backends), and on the rollout backend the
copies with a :class:`~biped_env.world.disturbances.Sinusoid` or a
:class:`~biped_env.world.disturbances.BandLimitedNoise` (:meth:`DisturbanceForces._setup_batches`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from biped_env.world.disturbances import BandLimitedNoise, Disturbance, NoiseBatch, Sinusoid, SinusoidBatch

__all__ = ["DisturbanceForces"]

# A subclass keeps a batched evaluation if it overrides none of these (it may change how it is
# built and reset, as SeededNoise does).
_EVALUATION = ("axis_torque", "torso_force", "constant_until", "observe_phase")


def _batched_as(disturbance: Disturbance, base: type) -> bool:
    """Whether ``disturbance`` is a ``base`` that evaluates as ``base`` does."""
    kind = type(disturbance)
    return isinstance(disturbance, base) and all(getattr(kind, m) is getattr(base, m) for m in _EVALUATION)


class DisturbanceForces:
    """Applies each copy's disturbance for the coming step."""

    # The rollout backend's batches (see _setup_batches); none on the loop backend.
    _batches: tuple[tuple[SinusoidBatch | NoiseBatch, np.ndarray], ...] = ()  # (batch, its copies)
    _batch_slots: dict[int, tuple[SinusoidBatch | NoiseBatch, int]] = {}  # copy → (batch, index); not mutated
    _whole: SinusoidBatch | NoiseBatch | None = None  # a batch of every copy
    _loose: list[int] | None = None  # the copies evaluated one by one (None: every copy)
    _unbatched: frozenset[int] = frozenset()  # copies whose noise cannot be drawn ahead

    def _setup_batches(self) -> None:
        """Group the copies whose disturbances have a batched evaluation (rollout backend):
        Sinusoid and BandLimitedNoise (and subclasses that evaluate as they do), each object in
        one copy only; the other copies stay loose. No batches when every copy has pulse trains
        (those have their own path, :meth:`_apply_pulses`)."""
        for batch, _ in self._batches:
            batch.release_all()
        self._batches, self._batch_slots, self._whole, self._loose = (), {}, None, None
        if self._pulses is not None:
            return
        counts: dict[int, int] = {}
        for d in self.disturbances:
            counts[id(d)] = counts.get(id(d), 0) + 1
        groups: dict[type, list[int]] = {Sinusoid: [], BandLimitedNoise: []}
        loose = []
        for i, d in enumerate(self.disturbances):
            if d is None:
                continue
            base = next((base for base in groups if _batched_as(d, base)), None)
            if base is None or counts[id(d)] > 1 or i in self._unbatched:
                loose.append(i)
            else:
                groups[base].append(i)
        kinds = {Sinusoid: SinusoidBatch, BandLimitedNoise: NoiseBatch}
        self._batches = tuple((kinds[base]([self.disturbances[i] for i in copies]), np.array(copies))
                              for base, copies in groups.items() if copies)
        self._batch_slots = {int(i): (batch, k) for batch, copies in self._batches
                             for k, i in enumerate(copies)}
        self._loose = loose
        if len(self._batches) == 1 and len(self._batches[0][1]) == self.num:
            self._whole = self._batches[0][0]

    def _reset_disturbance(self, i: int, rng: np.random.Generator) -> None:
        """Start copy i's disturbance on a new episode (``rng``: the env's generator of copy i).

        Its batch gives the process back first (the reset finds the object as if it had drawn
        step by step) and reads it again after."""
        self._steady_until[i] = -math.inf
        self._pulse_on[i] = False
        self._pulses_slack = -math.inf
        disturbance = self.disturbances[i]
        if disturbance is None:
            return
        slot = self._batch_slots.get(i)
        if slot is not None:
            slot[0].release(slot[1])
        disturbance.reset(rng, self.dt)
        if slot is not None:
            batch, k = slot
            batch.refresh(k)
            shared = batch.shares_generator(k, rng)
            if shared:  # one by one from now on: their draws interleave with other draws
                copies = next(c for b, c in self._batches if b is batch)
                self._unbatched = self._unbatched | {int(copies[j]) for j in shared}
                self._setup_batches()

    def _apply_batched(self, times: np.ndarray, stepped: np.ndarray, everyone: bool) -> list[int] | None:
        """The batched copies' axis torques for the coming step into ``dist`` (rollout backend);
        ``times``: every copy's clock (s).

        Returns the stepping copies written (their u = Aᵀ·d still to set), or None when one
        batch holds every copy and all step: then u is set too."""
        dist = self.dist
        if everyone and self._whole is not None:
            self._whole.advance(times, dist)
            self._qfrc_rows_dof[:] = self.axes.joint_torque(dist)  # u = Aᵀ·d
            return None
        changed: list[int] = []
        for batch, copies in self._batches:
            local = None if everyone else np.flatnonzero(stepped[copies])
            picked = copies if local is None else copies[local]
            out = np.empty((len(picked), 5))
            if local is None:
                batch.advance(times[picked], out)
            else:
                batch.advance_rows(local, times[picked], out)
            dist[picked] = out
            changed += picked.tolist()
        # (a batched copy never has a torso push: its push_force stays 0)
        return changed

    def _apply_pulses(self, stepped: np.ndarray, times: Callable[[], np.ndarray],
                      qfrc_rows: Sequence[np.ndarray]) -> None:
        """The pulse trains of all copies at once; rewrite the forces only where one switched.

        Nothing is evaluated while no copy can reach its next edge: ``_pulses_slack`` (s) is
        min_i(constant_until_i − t_i) over the copies' clocks at the coming step, counted down
        by dt a step (a copy that does not step only has more slack than that) and −∞ after a
        reset, so clocks that differ (copies reset at other times) keep their skips."""
        slack = self._pulses_slack
        if slack > 0.0:
            self._pulses_slack = slack - self.dt
            return
        times = times()
        on = self._pulses.on(times)
        self._pulses_slack = self._pulses.slack(times, on) - self.dt
        due = on != self._pulse_on
        changed = due & stepped
        if (due & ~stepped & ~self.diverged).any():
            # A copy skipped this step (being reset) still has a switch to make: look again next step.
            self._pulses_slack = -math.inf
        if not changed.any():
            return
        switched = np.flatnonzero(changed)
        for i in switched:
            self.dist[i] = self._pulses.torque_on[i] if on[i] else 0.0
            self.axes.joint_torque(self.dist[i], out=qfrc_rows[i])  # u = Aᵀ·d
        self._pulse_on[switched] = on[switched]

    def _apply_disturbance(self, i: int, disturbance: Disturbance, d: mujoco.MjData | None,
                           qfrc: np.ndarray, t: float | None = None) -> None:
        """Set copy i's applied forces ``qfrc`` for the coming step; record its axis torques.

        ``d``: copy i's MjData at the current state (None: synced from the state on demand)."""
        if t is None:
            t = d.time
        if t < self._steady_until[i]:
            return  # the disturbance promised no change before then: qfrc_applied holds it
        torque = disturbance.axis_torque(t)
        force = disturbance.torso_force(t)
        self._steady_until[i] = disturbance.constant_until(t) if force is None else -math.inf
        dist = self.dist[i]
        dist[:] = torque
        if force is not None or self._any_push:  # (recorded for the stance foot's reaction)
            self.push_force[i] = 0.0 if force is None else force
            self._any_push = True
        if force is not None:
            # The push as equivalent axis torques: Jᵀ·F at the torso CoM (current state),
            # mapped to the axes by A⁻ᵀ, and applied with the rest through qfrc_applied.
            d = self.sync(i) if d is None else d
            mujoco.mj_kinematics(self.model, d)
            mujoco.mj_comPos(self.model, d)
            push = self._push
            push[:] = 0.0
            body = self.index.torso_body_id
            mujoco.mj_applyFT(self.model, d, force, self._zero3, d.xipos[body], body, push)
            dist += self.axes.axis_torque(push[self.index.dof_adr])  # A⁻ᵀ·Jᵀ·F
        self.axes.joint_torque(dist, out=qfrc)  # u = Aᵀ·d

    # ------------------------------------------------------------------ sensors
