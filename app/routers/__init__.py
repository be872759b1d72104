"""The REST API's routers, one per resource (FastAPI's larger-application layout).

Each module holds an ``APIRouter`` named ``router``; :func:`app.api.create_app` includes them
all. Routers reach the process's :class:`~app.routers.deps.AppState` through the dependencies in
:mod:`app.routers.deps` (never a module global), so one process can serve several apps in tests.
"""
