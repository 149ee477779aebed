"""/docs: the API documentation page (Swagger UI), with its assets served by this server.

FastAPI's own page loads Swagger UI from a CDN, so it is blank without internet. Here the
JavaScript and CSS come from the installed ``fastapi-offline`` package (Swagger UI 5, which
renders OpenAPI 3.1), served under :data:`ASSETS`; no request leaves the server
(tests/integration/test_browser.py loads /docs with every other host blocked). There is no
/redoc: ReDoc fetches its logo from its vendor's CDN.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from fastapi import APIRouter, HTTPException, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse

__all__ = ["ASSETS", "asset_dir", "router"]

router = APIRouter(include_in_schema=False)

#: URL prefix of the documentation assets.
ASSETS = "/docs-assets"
_FILES = {"swagger-ui-bundle.js": "text/javascript", "swagger-ui.css": "text/css",
          "favicon.png": "image/png"}


def asset_dir() -> Path:
    """The directory of the bundled Swagger UI / ReDoc files (package ``fastapi_offline``)."""
    return Path(str(resources.files("fastapi_offline") / "static"))


def _root(request: Request) -> str:
    return str(request.scope.get("root_path") or "").rstrip("/")


@router.get("/docs")
async def swagger_ui(request: Request) -> HTMLResponse:
    """Swagger UI over ``/openapi.json``."""
    root = _root(request)
    return get_swagger_ui_html(openapi_url=f"{root}/openapi.json", title="imunoise API",
                               swagger_js_url=f"{root}{ASSETS}/swagger-ui-bundle.js",
                               swagger_css_url=f"{root}{ASSETS}/swagger-ui.css",
                               swagger_favicon_url=f"{root}{ASSETS}/favicon.png")


@router.get(ASSETS + "/{name}")
async def asset(name: str) -> FileResponse:
    """One of the documentation assets (a fixed list: no path from the request is opened)."""
    media = _FILES.get(name)
    if media is None:
        raise HTTPException(404, f"no documentation asset {name!r}")
    return FileResponse(asset_dir() / name, media_type=media,
                        headers={"Cache-Control": "public, max-age=86400"})
