"""The four Jaco reach tasks, built from dm_control.manipulation parts as URLB builds them.

Parts: arenas.Standard, the Kinova Jaco arm and hand (robots.make_arm / make_hand, attached at
robots.ARM_OFFSET), a Duplo brick as the target at a fixed (x, y, 0.001) with a uniform
z-rotation and settled physics, the tool centre point initialised uniformly in the box
(-0.1, -0.1, 0.2)-(0.1, 0.1, 0.4) pointing down with a random grasp, and the reward
tolerance(|tcp - target|, bounds=(0, 0.05), margin=0.05) (Gaussian sigmoid).

Every observable is left disabled, so no camera is rendered by dm_control: the camera env
renders only the agent's view. URLB's front_close camera is added to the arena as a plain MJCF
camera (it renders only when the fixed variant asks for it).
"""
from __future__ import annotations

import numpy as np

from harness.envs.tasks import TaskSpec

_TARGET_RADIUS = 0.05
_PROP_Z = 0.001
_TCP_BOX = ((-0.1, -0.1, 0.2), (0.1, 0.1, 0.4))
# URLB / dm_control manipulation's FRONT_CLOSE camera.
_FRONT_CLOSE = dict(name="front_close", pos=(0.0, -0.6, 0.75), xyaxes=(1.0, 0.0, 0.0, 0.0, 0.7, 0.75))


def _build_task(spec: TaskSpec):
    from dm_control import composer
    from dm_control.composer import initializers
    from dm_control.composer.variation import distributions
    from dm_control.entities import props
    from dm_control.manipulation.shared import arenas, constants, observations, robots, workspaces
    from dm_control.utils import rewards

    off = observations.ObservableSpec(enabled=False, update_interval=1, buffer_size=1, delay=0,
                                      aggregator=None, corruptor=None)
    off_cam = observations.CameraObservableSpec(height=64, width=64, **off._asdict())
    no_obs = observations.ObservationSettings(proprio=off, ftt=off, prop_pose=off, camera=off_cam)

    class JacoReach(composer.Task):
        """Reach a Duplo brick at a fixed table position with the Jaco hand."""

        def __init__(self, target_xy):
            self._arena = arenas.Standard()
            self._arm = robots.make_arm(obs_settings=no_obs)
            self._hand = robots.make_hand(obs_settings=no_obs)
            self._arm.attach(self._hand)
            self._arena.attach_offset(self._arm, offset=robots.ARM_OFFSET)
            self._arena.mjcf_model.worldbody.add("camera", **_FRONT_CLOSE)
            self.control_timestep = constants.CONTROL_TIMESTEP
            self._tcp_init = initializers.ToolCenterPointInitializer(
                self._hand, self._arm, position=distributions.Uniform(*_TCP_BOX),
                quaternion=workspaces.DOWN_QUATERNION)
            self._prop = props.Duplo()
            self._target = workspaces.add_target_site(
                body=self._prop.mjcf_model.worldbody, radius=_TARGET_RADIUS, visible=False,
                rgba=constants.RED, name="target_site")
            self._arena.add_free_entity(self._prop)
            where = (float(target_xy[0]), float(target_xy[1]), _PROP_Z)
            self._placer = initializers.PropPlacer(
                props=[self._prop], position=distributions.Uniform(where, where),
                quaternion=workspaces.uniform_z_rotation, settle_physics=True)
            # Spawn-area sites as in URLB; they sit in a hidden site group and never render.
            body = self._arena.mjcf_model.worldbody
            workspaces.add_bbox_site(body=body, lower=_TCP_BOX[0], upper=_TCP_BOX[1],
                                     rgba=constants.GREEN, name="tcp_spawn_area")
            workspaces.add_bbox_site(body=body, lower=where, upper=where,
                                     rgba=constants.BLUE, name="target_spawn_area")

        @property
        def root_entity(self):
            return self._arena

        def initialize_episode(self, physics, random_state):
            self._hand.set_grasp(physics, close_factors=random_state.uniform())
            self._tcp_init(physics, random_state)
            self._placer(physics, random_state)

        def get_reward(self, physics):
            tcp = physics.bind(self._hand.tool_center_point).xpos
            target = physics.bind(self._target).xpos
            return rewards.tolerance(float(np.linalg.norm(tcp - target)),
                                     bounds=(0.0, _TARGET_RADIUS), margin=_TARGET_RADIUS)

    return composer, JacoReach(spec.target_xy)


def load_jaco(spec: TaskSpec, seed: int):
    """A composer.Environment for the Jaco task `spec`, seeded with `seed`, already compiled.

    No composer time limit: the camera env truncates at spec.episode_steps agent steps
    (250 control steps of 0.04 s), which avoids the 249-vs-250 float rounding of a 10 s limit.
    """
    if spec.target_xy is None:
        raise ValueError(f"{spec.name}: a Jaco task needs target_xy")
    composer, task = _build_task(spec)
    env = composer.Environment(task, random_state=seed, strip_singleton_obs_buffer_dim=True,
                               recompile_mjcf_every_episode=False, max_reset_attempts=10)
    # The first reset compiles the physics; after it the model (and our renderer on it) is stable.
    env.reset()
    return env


def reseed_jaco(env, seed: int) -> None:
    """Reseed the composer env's RandomState in place."""
    env.random_state.seed(seed)


def substeps_jaco(env) -> int:
    """MuJoCo steps per control step (0.04 s / the arena's 0.002 s)."""
    return int(round(env.task.control_timestep / env.physics.model.opt.timestep))
