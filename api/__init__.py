"""robofarm's REST API: launch runs, watch their progress and diversity, fetch robots.

``create_app`` builds the FastAPI application over one database (SQLite file or
PostgreSQL, by URL); ``robofarm serve`` runs it under uvicorn with a coordinator beside it.
Modules, one job each: ``app`` (the factory and error mapping), ``deps`` (per-request
session, validated ids), ``schemas`` (request and response bodies), ``validation`` (run
requests through the CLI's own ``build_config``), ``queries`` (reads only the API makes),
``routes`` (the endpoints).
"""

from robofarm.api.app import create_app

__all__ = ["create_app"]
