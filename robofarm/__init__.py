"""The ``robofarm`` command line: one front for every component."""

from robofarm import glenv

glenv.choose()  # before any module imports MuJoCo, which reads MUJOCO_GL only then
