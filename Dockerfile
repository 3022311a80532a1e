# One image for every robofarm container: the Ray head (API + coordinator) and the workers.
# Build: docker compose build   (or: docker build -t robofarm:0.1.0 .)
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    # One thread per task: each Ray task is one CPU (robofarm sets this per task as well).
    OMP_NUM_THREADS=1 \
    OPENBLAS_NUM_THREADS=1 \
    MKL_NUM_THREADS=1 \
    # The native collision filter (worker/collision.py), compiled into the image below.
    ROBOFARM_CACHE_DIR=/opt/robofarm/cache \
    # Pictures and videos of robots, headless: MuJoCo's renderer on Mesa's EGL (CPU).
    MUJOCO_GL=egl

# A C compiler for the native height-field collision filter: without it simulations give
# the same results about 1.5x slower (worker/collision.py). EGL and Mesa's software driver
# for `robofarm render` and the API's image.png and video.mp4 (worker/render.py), and
# OSMesa, the fallback with MUJOCO_GL=osmesa where EGL cannot start.
RUN apt-get update \
    && apt-get install -y --no-install-recommends gcc libc6-dev \
       libegl1 libgl1 libopengl0 libgles2 libegl-mesa0 libgl1-mesa-dri libosmesa6 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/robofarm
# Dependencies first, so that a code change does not reinstall MuJoCo, Ray and the rest;
# exactly the locked versions (requirements.lock), so the image simulates as a venv made
# from the lock does.
COPY pyproject.toml README.md requirements.lock ./
RUN mkdir robofarm && touch robofarm/__init__.py \
    && pip install -c requirements.lock ".[render]" \
    && pip uninstall -y robofarm
COPY robot ./robot
COPY worker ./worker
COPY coordinator ./coordinator
COPY db ./db
COPY api ./api
COPY analysis ./analysis
# robofarm/ holds the import namespace: symbolic links to the folders above (robofarm.db is db/).
COPY robofarm ./robofarm
RUN pip install --no-deps . && rm -rf /opt/robofarm/build \
    && python -c "from robofarm.worker import collision; s = collision.install(); print(s); raise SystemExit(0 if s.active else 1)" \
    && python -c "import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 32, 32).render(); print('EGL renders')"

# Ray keeps its sessions and logs under /tmp/ray; runs and their SQLite files (if any) in /data.
RUN useradd --create-home --uid 1000 robofarm && mkdir /data && chown robofarm /data
USER robofarm
WORKDIR /data

# 8000: the REST API. 6379: Ray's GCS (head only). Ray's other ports are chosen at start.
EXPOSE 8000 6379
CMD ["robofarm", "--help"]
