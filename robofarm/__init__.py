"""The ``robofarm`` command line: one front for every component."""

from robofarm.worker import glenv, numerics

numerics.pin()  # before any module imports numpy, which reads its switch only then
glenv.choose()  # before any module imports MuJoCo, which reads MUJOCO_GL only then
