"""Gymnasium environments of fj-gym. `import fj_gym` registers `FlexJointClearance-v0`."""
from __future__ import annotations

ENV_ID = "FlexJointClearance-v0"


def register_envs() -> None:
    import gymnasium as gym

    if ENV_ID in gym.registry:
        return
    gym.register(id=ENV_ID, entry_point="fj_gym.envs.flex_joint_clearance:FlexJointClearanceEnv",
                 vector_entry_point="fj_gym.envs.vector:FlexJointClearanceVectorEnv")


def __getattr__(name):
    if name == "FlexJointClearanceEnv":
        from .flex_joint_clearance import FlexJointClearanceEnv

        return FlexJointClearanceEnv
    if name == "FlexJointClearanceVectorEnv":
        from .vector import FlexJointClearanceVectorEnv

        return FlexJointClearanceVectorEnv
    raise AttributeError(name)
