"""Gymnasium envs, the simulated robot, rewards, domain randomization (imports mujoco lazily).

`import hexpipe.sim` registers `hexpipe/HexapodCPG-v0` and `hexpipe/HexapodJoints-v0` (entry
points are strings: mujoco loads when an env is made). Skipped where gymnasium is absent
(the robot's base install uses `hexpipe.sim.params` and `env_config` without it).
"""

# Default episode: EnvConfig.episode_s / ControlConfig.policy_dt_s (20 s at 50 Hz). An env made
# with another episode_s truncates itself; pass gym.make(..., max_episode_steps=N) to match.
MAX_EPISODE_STEPS = 1000


def _register_envs() -> None:
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # pragma: no cover - the robot's base install has no gymnasium
        return
    for env_id, entry in (("hexpipe/HexapodCPG-v0", "hexpipe.sim.env:HexapodCPGEnv"),
                          ("hexpipe/HexapodJoints-v0", "hexpipe.sim.env:HexapodJointsEnv")):
        if env_id not in registry:
            register(id=env_id, entry_point=entry, disable_env_checker=True,
                     max_episode_steps=MAX_EPISODE_STEPS)


_register_envs()
