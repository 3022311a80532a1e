"""The app's media store as a request dependency (``create_app`` makes one per app)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from robofarm.api.media import MediaStore


def get_media(request: Request) -> MediaStore:
    media: MediaStore = request.app.state.media
    return media


MediaDep = Annotated[MediaStore, Depends(get_media)]
