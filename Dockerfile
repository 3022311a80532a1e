# One image for every robofarm container: the Ray head (API + coordinator) and the workers.
# Build: scripts/images (it picks the base: python:3.11-slim where an image registry answers,
# else a Debian bookworm base it makes from Debian's archive), or by hand:
#   docker build --build-arg BASE=python:3.11-slim -t robofarm:0.1.0 .
# Either base is Debian bookworm with Python 3.11, so the image has the physics fingerprint of
# a venv made from requirements.lock (robofarm.worker.stack; tests/deploy/containers).
ARG BASE=python:3.11-slim

# --- build: the venv from the lock, the native collision filter compiled, the venv trimmed --
FROM ${BASE} AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 ROBOFARM_CACHE_DIR=/opt/robofarm/cache
# A C compiler and headers for the filter (worker/collision.py), and binutils' strip: this
# stage only. The image below has neither; it ships the compiled filter instead.
RUN apt-get update \
    && apt-get install -y --no-install-recommends gcc libc6-dev binutils \
    && rm -rf /var/lib/apt/lists/*
# A venv, the same path in both stages (it is copied whole): Debian's Python refuses
# system-wide pip, and the venv keeps the image's packages apart from the base's.
RUN python3 -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
WORKDIR /opt/robofarm/src
# Dependencies first, so that a code change does not reinstall MuJoCo, Ray and the rest;
# exactly the locked versions (requirements.lock), so the image simulates as a venv made
# from the lock does. (The README, which pyproject.toml names, comes with the code: an edit
# of it must not reinstall the dependencies.)
COPY pyproject.toml requirements.lock ./
RUN mkdir robofarm && touch robofarm/__init__.py README.md \
    && pip install -c requirements.lock ".[render]" \
    && pip uninstall -y robofarm
COPY README.md ./
COPY robot ./robot
COPY worker ./worker
COPY coordinator ./coordinator
COPY db ./db
COPY api ./api
COPY analysis ./analysis
COPY experiments ./experiments
COPY bench ./bench
# robofarm/ holds the import namespace: symbolic links to the folders above (robofarm.db is db/).
COPY robofarm ./robofarm
RUN pip install --no-deps . \
    && python -c "from robofarm.worker import collision; s = collision.install(); print(s); raise SystemExit(0 if s.active else 1)"
# What a farm never runs, left out of the image (each is a size the README's table names):
# Ray's Java jars, the dashboard's source maps and Ray's libraries for other work (RLlib,
# Data, Serve, Train, Tune, LLM; Ray's agent loads its modules only where they import);
# every package's own test suite; pip and setuptools (nothing installs at run time); the
# symbol tables of the native extensions and of Ray's two servers (`strip --strip-unneeded`:
# the code is unchanged; MuJoCo's own library, the physics, and the libraries that
# auditwheel grafted into the *.libs folders are left as they come); the byte-code caches,
# about a fifth of the venv: the image's Python writes its own under /tmp on first import
# (PYTHONPYCACHEPREFIX below), once per container.
RUN site=/opt/venv/lib/python3.11/site-packages \
    && rm -rf "$site/ray/jars" "$site/ray/rllib" "$site/ray/data" "$site/ray/serve" \
        "$site/ray/train" "$site/ray/tune" "$site/ray/llm" \
    && find "$site/ray/dashboard" -name '*.map' -delete \
    && find "$site" -depth -type d -name tests -prune -exec rm -rf {} + \
    && pip uninstall -y -q pip setuptools \
    && find "$site" -name '*.so*' -type f ! -path '*.libs/*' ! -path "$site/mujoco/*" \
        -exec strip --strip-unneeded {} + \
    && strip --strip-unneeded "$site/ray/core/src/ray/gcs/gcs_server" \
        "$site/ray/core/src/ray/raylet/raylet" \
    && find /opt/venv -depth -type d -name __pycache__ -prune -exec rm -rf {} +

# --- the image: the venv and the compiled filter on the bare base -------------------------
FROM ${BASE}
ENV PYTHONUNBUFFERED=1 \
    PATH=/opt/venv/bin:$PATH \
    PYTHONPYCACHEPREFIX=/tmp/robofarm-pycache \
    # One thread per task: each Ray task is one CPU (robofarm sets this per task as well).
    OMP_NUM_THREADS=1 \
    OPENBLAS_NUM_THREADS=1 \
    MKL_NUM_THREADS=1 \
    # The native collision filter (worker/collision.py), compiled in the build stage.
    ROBOFARM_CACHE_DIR=/opt/robofarm/cache \
    # Pictures and videos of robots, headless: MuJoCo's renderer on Mesa's EGL (CPU).
    MUJOCO_GL=egl
# EGL and Mesa's software driver for `robofarm render` and the API's image.png and video.mp4
# (worker/render.py), and OSMesa, the fallback with MUJOCO_GL=osmesa where EGL cannot start.
# Without apt's caches and the packages' documentation (their licences kept).
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
       libegl1 libgl1 libopengl0 libgles2 libegl-mesa0 libgl1-mesa-dri libosmesa6 \
    && apt-get clean \
    && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /var/cache/debconf/*-old \
       /var/log/apt /var/log/dpkg.log /usr/share/man/* /usr/share/locale/* \
    && find /usr/share/doc -type f ! -name copyright -delete
COPY --from=build /opt/venv /opt/venv
COPY --from=build /opt/robofarm/cache /opt/robofarm/cache
# The filter loads without a compiler, and MuJoCo's renderer draws: the build fails otherwise.
RUN export PYTHONDONTWRITEBYTECODE=1 \
    && python -c "from robofarm.worker import collision; s = collision.install(); print(s); raise SystemExit(0 if s.active else 1)" \
    && python -c "import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 32, 32).render(); print('EGL renders')" \
    && ! command -v gcc && ! command -v cc

# Ray keeps its sessions and logs under /tmp/ray; runs and their SQLite files (if any) in /data.
RUN useradd --create-home --uid 1000 robofarm && mkdir /data && chown robofarm /data
USER robofarm
WORKDIR /data

# 8000: the REST API. 6379: Ray's GCS (head only). Ray's other ports are chosen at start.
EXPOSE 8000 6379
CMD ["robofarm", "--help"]
