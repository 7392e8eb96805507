"""The API: a thin FastAPI layer over `semantic_twin.world.World`, assembled from its routers.

Routers: api/objects.py (homes, objects, planning), api/sparql.py (SPARQL 1.1 Protocol),
api/tasks.py (feasibility, simulation), api/robots.py (robot state, telemetry WebSocket),
api/events.py (the change stream, object history), api/robots_commands.py (robot commands, task
execution). Bounds on clients: api/limits.py; who may do what: api/auth.py; every error answer: api/errors.py.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import AsyncIterator, Iterable, Sequence

from fastapi import FastAPI
from fastapi_offline import FastAPIOffline

from semantic_twin.sparql_guard import QueryLimits
from semantic_twin.world import World

from .auth import Auth, HostCheck, Principal
from .docs_ui import complete_openapi
from .errors import install_error_handlers
from .events import events_router
from .homes import homes_router
from .limits import AnonymousLimit, BodyGuard, Limits
from .objects import objects_router
from .query_runner import make_runner
from .robots import robots_router
from .robots_commands import robot_commands_router
from .service_relay import ServiceRelay
from .sparql import install_sparql
from .tasks import tasks_router

MAX_BODY_BYTES = Limits().max_body_bytes


def create_app(world: World, *, token: str | None, auth_reads: bool = False, query_timeout_s: float = 10.0,
               default_home: str = "paper_lab", max_abandoned_queries: int = 2,
               scoped_tokens: Iterable[tuple[str, Principal]] = (), limits: Limits = Limits(),
               query_limits: QueryLimits = QueryLimits(), allowed_hosts: Sequence[str] | None = None,
               isolation: str = "auto", query_workers: int = 2) -> FastAPI:
    """The REST API and the SPARQL endpoint over `world`.

    `isolation`: 'auto' evaluates queries in worker processes when the store is embedded on disk,
    else on threads; 'thread' or 'process' force one. `allowed_hosts`: Host names to accept (None:
    any), the DNS-rebinding guard of a loopback server.
    """
    auth = Auth(token, auth_reads, scoped_tokens)
    if not (query_timeout_s > 0 and math.isfinite(query_timeout_s)):
        raise ValueError("query_timeout_s must be a positive number of seconds")
    runner = make_runner(world, timeout_s=query_timeout_s, max_abandoned=max_abandoned_queries,
                         workers=query_workers, isolation=isolation)
    relay = ServiceRelay(query_limits) if query_limits.service_allow else None

    @contextlib.asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        yield
        runner.close()
        if relay is not None:
            relay.close()

    app = FastAPIOffline(  # Swagger UI and ReDoc assets from the package: /docs works offline
        lifespan=lifespan,
        title="semantic-twin",
        version="0.1.0",
        description=(
            "REST and SPARQL 1.1 access to the semantic digital twin. Every endpoint under "
            "`/homes/{home}` has a shortcut without that prefix for the default home "
            f"(`{default_home}`). Writes need `Authorization: Bearer <token>`. Every error answers "
            '`{"error", "detail"}`.'
        ),
    )
    complete_openapi(app)
    app.state.world = world
    app.state.default_home = default_home
    app.state.auth = auth
    install_error_handlers(app)
    app.include_router(objects_router(world, auth, default_home=default_home))
    app.include_router(homes_router(world, auth))

    app.state.query_runner = runner
    app.state.service_relay = relay
    install_sparql(app, world, runner, auth, default_home=default_home, limits=query_limits, relay=relay)

    app.include_router(tasks_router(world, auth, default_home=default_home))
    app.include_router(robots_router(world, auth, default_home=default_home))
    app.include_router(events_router(world, auth, default_home=default_home))
    app.include_router(robot_commands_router(world, auth, default_home=default_home))

    # Outermost last: Host check, then anonymous concurrency, then the body read.
    app.add_middleware(BodyGuard, limits=limits)
    app.add_middleware(AnonymousLimit, limits=limits)
    if allowed_hosts is not None:
        app.add_middleware(HostCheck, allowed=allowed_hosts)
    return app


__all__ = ["create_app", "MAX_BODY_BYTES"]
