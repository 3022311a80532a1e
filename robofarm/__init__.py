"""The ``robofarm`` command line: one front for every component."""

from robofarm.worker import glenv

glenv.choose()  # before any module imports MuJoCo, which reads MUJOCO_GL only then
