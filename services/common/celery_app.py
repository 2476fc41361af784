"""The one Celery app factory. Rules (docs/architecture.md): JSON only, late acks, reject on worker loss, prefetch
1, one queue per service (each send names it), soft < hard time limit < the broker's visibility timeout
(checked by Settings)."""

from __future__ import annotations

from celery import Celery

from services.common.settings import Settings


def make_celery(settings: Settings) -> Celery:
    if not settings.broker_url:
        raise ValueError("GROW2_BROKER_URL is not set (embedded mode has no Celery app)")
    app = Celery("grow2", broker=settings.broker_url, backend=settings.broker_url)
    app.conf.update(
        task_serializer="json",
        result_serializer="json",
        accept_content=["json"],
        result_accept_content=["json"],
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        worker_prefetch_multiplier=1,
        task_soft_time_limit=settings.soft_time_limit,
        task_time_limit=settings.hard_time_limit,
        broker_transport_options={"visibility_timeout": settings.visibility_timeout},
        result_backend_transport_options={"visibility_timeout": settings.visibility_timeout},
        result_expires=3600,
        # No task_routes: every send names its queue (the stage graph's), and a retry goes back to the
        # queue it came from.
        task_default_queue="grounder",
        task_create_missing_queues=True,
        broker_connection_retry_on_startup=True,
        worker_cancel_long_running_tasks_on_connection_loss=True,
    )
    return app
