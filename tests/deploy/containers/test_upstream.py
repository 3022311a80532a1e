"""scripts/images' upstream path for real: the bases pulled from an image registry.

No registry answers on a closed network, so the test runs one on this host's loopback:
Debian's docker-registry (the CNCF distribution registry), holding the bases scripts/images
made for the package under the upstream names, ``python:3.11-slim`` and ``postgres:16``. It
stands in for a registry or a mirror: what is exercised is the path (ROBOFARM_REGISTRY, the
pulls, the names exported, robofarm's image built FROM the pulled base), not the upstream
images' contents. scripts/images, pointed at it and made to insist on it
(``ROBOFARM_UPSTREAM=1``: no fallback to Debian's bases), pulls both through the registry's
own protocol; the image built on the pulled base has the registry's layers at its bottom and
the physics fingerprint of a venv made from the lock. Docker's layer cache holds every build
step already (the pulled base is the same image as the package's), so the test costs a
push, two pulls and a cached build.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

from robofarm.worker.stack import current
from tests.deploy.containers.conftest import STAGE
from tests.deploy.containers.farm import Images, build_images, docker, free_port

pytestmark = [pytest.mark.container, pytest.mark.slow]

UPSTREAM = {"python": "3.11-slim", "postgres": "16"}
"""The upstream bases scripts/images asks a registry for: repository and tag."""
IMAGE = "robofarm:upstream-check"
STACK = (
    "import json; from robofarm.worker.stack import current; print(json.dumps(current().as_dict()))"
)
CONFIG = """\
version: 0.1
log:
  level: info
  accesslog:
    disabled: false
storage:
  filesystem:
    rootdirectory: {root}
http:
  addr: 127.0.0.1:{port}
"""
MANIFEST = "application/vnd.docker.distribution.manifest.v2+json"


@dataclass(frozen=True)
class Registry:
    """A registry on loopback: its name prefix (``127.0.0.1:PORT``) and its access log."""

    prefix: str
    log: Path

    @property
    def url(self) -> str:
        return f"http://{self.prefix}"

    def name(self, repository: str) -> str:
        return f"{self.prefix}/{repository}:{UPSTREAM[repository]}"

    def requests(self) -> list[str]:
        """The request lines of the access log: ``GET /v2/... HTTP/1.1" 200``."""
        lines = self.log.read_text(errors="replace").splitlines()
        return [line.split('"', 1)[1] for line in lines if line.startswith("127.0.0.1 - ")]

    def digest(self, repository: str) -> str:
        """The digest of the manifest the registry serves for ``repository``'s tag."""
        url = f"{self.url}/v2/{repository}/manifests/{UPSTREAM[repository]}"
        answer = httpx.head(url, headers={"Accept": MANIFEST}, timeout=30)
        answer.raise_for_status()
        return answer.headers["Docker-Content-Digest"]

    def diff_ids(self, repository: str) -> list[str]:
        """The layers (uncompressed digests) of the image the registry serves for
        ``repository``, from its manifest's config blob."""
        base = f"{self.url}/v2/{repository}"
        manifest = httpx.get(
            f"{base}/manifests/{UPSTREAM[repository]}", headers={"Accept": MANIFEST}, timeout=30
        )
        manifest.raise_for_status()
        config = httpx.get(f"{base}/blobs/{manifest.json()['config']['digest']}", timeout=30)
        config.raise_for_status()
        layers: list[str] = config.json()["rootfs"]["diff_ids"]
        return layers


def _wait_until_it_answers(url: str, server: subprocess.Popen[bytes], log: Path) -> None:
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        if server.poll() is not None:
            break
        try:
            if httpx.get(url, timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    pytest.fail(f"the registry did not start:\n{log.read_text(errors='replace')[-3000:]}")


@pytest.fixture(scope="module")
def registry(images: Images, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Registry]:
    """A registry on loopback holding the package's bases under the upstream names, with
    no local copy of those names left, so that scripts/images has to pull them."""
    binary = shutil.which("docker-registry") or shutil.which("registry")
    if binary is None:
        pytest.skip("no image registry to run here (apt-get install docker-registry)")
    workdir = tmp_path_factory.mktemp("registry")
    port = free_port()
    config = workdir / "config.yml"
    config.write_text(CONFIG.format(root=workdir / "storage", port=port))
    log = workdir / "registry.log"
    with log.open("ab") as out:
        server = subprocess.Popen(
            [binary, "serve", str(config)],
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    mirror = Registry(f"127.0.0.1:{port}", log)
    local = {"python": images.base, "postgres": images.postgres}
    try:
        _wait_until_it_answers(f"{mirror.url}/v2/", server, log)
        for repository, image in local.items():
            docker("tag", image, mirror.name(repository))
            docker("push", mirror.name(repository), timeout=900)
            docker("rmi", mirror.name(repository))  # only the name: the image stays
        yield mirror
    finally:
        for repository in UPSTREAM:
            docker("rmi", mirror.name(repository), check=False)
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()
        shutil.rmtree(workdir / "storage", ignore_errors=True)


def test_the_image_is_built_from_bases_pulled_from_a_registry(
    images: Images, registry: Registry
) -> None:
    before = len(registry.requests())
    pulled = build_images(
        ROBOFARM_REGISTRY=registry.prefix, ROBOFARM_UPSTREAM="1", ROBOFARM_IMAGE=IMAGE
    )
    STAGE["upstream"] = pulled
    try:
        # The upstream names, through the registry: scripts/images exported them and pulled
        # them, with no fallback: the registry resolved each tag for Docker (a HEAD or a GET;
        # Docker fetches a manifest whose digest it does not hold yet, so only the first pull
        # after the push GETs it), and the pulled name is that manifest's, by digest.
        assert (pulled.base, pulled.postgres) == (
            registry.name("python"),
            registry.name("postgres"),
        ), pulled.log
        assert "no image registry answers" not in pulled.log
        served = registry.requests()[before:]
        for repository, tag in UPSTREAM.items():
            resolved = rf'(GET|HEAD) /v2/{repository}/manifests/{tag} HTTP/1\.1" 200 '
            assert any(re.match(resolved, r) for r in served), (resolved, served[-20:])
            name = registry.name(repository)
            digests = json.loads(docker("image", "inspect", "-f", "{{json .RepoDigests}}", name))
            by_digest = f"{registry.prefix}/{repository}@{registry.digest(repository)}"
            assert by_digest in digests, (by_digest, digests)

        # Built FROM the pulled base: the layers the registry serves are the image's first.
        base = registry.diff_ids("python")
        layers = json.loads(docker("image", "inspect", "-f", "{{json .RootFS.Layers}}", IMAGE))
        assert layers[: len(base)] == base and len(layers) > len(base), (base, layers)
        assert f"building {IMAGE} on {registry.name('python')}" in pulled.log

        # One physics: the image's fingerprint is a venv's made from the lock.
        out = docker("run", "--rm", IMAGE, "python", "-c", STACK, timeout=300)
        inside = json.loads(out.strip().splitlines()[-1])
        here = current().as_dict()
        assert inside["fingerprint"] == here["fingerprint"], (inside, here)
        assert inside["packages"] == here["packages"]
        assert inside["native_filter"] is True
    finally:
        docker("rmi", IMAGE, check=False)
