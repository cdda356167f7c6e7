"""``GET /healthz``: liveness, no auth."""

from fastapi import APIRouter

from ...models import Health

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health)
def healthz() -> Health:
    return Health()
