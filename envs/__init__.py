"""Gymnasium and PettingZoo environments: thin shells over the packages below.

Importing ``envs`` registers the Gymnasium ids under ``robosphere/``. The bin-picking cell's
eye-to-hand calibration procedure is :func:`calibrate_bin_pick`.
"""

from envs.bin_pick_calibration import calibrate_bin_pick
from envs.registration import (
    GYMNASIUM_ENVS,
    PETTINGZOO_ENVS,
    available_envs,
    make_pettingzoo,
    register_gymnasium_envs,
)

register_gymnasium_envs()

__all__ = ["GYMNASIUM_ENVS", "PETTINGZOO_ENVS", "available_envs", "calibrate_bin_pick", "make_pettingzoo",
           "register_gymnasium_envs"]
