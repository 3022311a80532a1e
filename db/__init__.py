"""robofarm's database layer: schema, migrations, sessions and every query.

One database holds many runs. The coordinator writes through these functions only (it
never writes SQL); the API and users' analysis read the same tables (see docs/schema.md).

Modules, one concept each: ``engine`` (URLs, engines), ``sessions`` (the ORM's
sessions over them), ``types`` (portable timestamps), ``tables`` (the metadata and the
tables a listing reads, in Core), ``models`` (the schema, mapping those tables and
declaring the rest), ``listing`` (the runs and their best so far, Core queries a
``Connection`` or a ``Session`` runs), ``migration`` (Alembic upgrades: ``migrate``),
``rows`` (frozen snapshots in and out), the queries by concern: ``runs`` (runs and their
leases), ``robots`` (robots, their results and samples), ``generations`` (populations,
statistics, diversity), ``reads`` (what the API and analysis read), ``studies`` (a
study and its runs, made in one transaction) and ``jobs`` (batches of learning tasks
beside the runs, ``job_rows`` their snapshots), over the private
``_checks`` (argument validation) and ``_sql`` (shared statement helpers); ``retry``
(transient-error retries), ``errors``; the write paths' timing is ``robofarm.bench.db``.
Every name is exported here, so callers write ``db.create_run(...)``, and imported the
first time it is asked for; the modules of this package import each other, never the
package itself.

Transaction convention
----------------------
Every query function takes a ``Session`` and runs its statements in the session's current
transaction; **the caller commits** (or rolls back on an exception). No query commits, so
the caller decides what is atomic, e.g.::

    with sessions() as session:          # sessions = db.session_factory(engine)
        won = db.claim_run(session, run_id, owner, ttl_seconds=60)
        session.commit()

The functions whose correctness depends on atomicity are written so that one statement
decides: ``claim_run`` and ``renew_lease`` are single conditional ``UPDATE``s (PostgreSQL
re-checks the condition after waiting for a competing writer's row lock; SQLite serialises
writers on the file lock), and ``record_result`` writes a robot's samples only if its own
conditional ``UPDATE ... WHERE status = 'pending'`` matched. Commit right after such a call:
until then the row (PostgreSQL) or the whole file (SQLite) stays locked for other writers.

Because writes are idempotent (``add_robots``, ``record_result``, ``write_generation``),
a transaction that failed in doubt (connection lost around the commit) can simply be run
again, which is what ``db.with_retries`` is for.

Query functions return frozen snapshots (``db.rows``), never ORM objects. Bad arguments
raise ``ValueError`` naming the argument; a missing run, robot or generation raises
``NotFoundError`` (a ``ValueError`` too).
"""

from typing import TYPE_CHECKING

from robofarm.lazy import lazy_exports

if TYPE_CHECKING:
    from robofarm.db.engine import (
        DEFAULT_DATABASE_URL,
        ENV_DATABASE_URL,
        make_engine,
        parse_url,
        resolve_url,
    )
    from robofarm.db.errors import NotFoundError, TransientError
    from robofarm.db.generations import (
        generation_stats,
        generations_missing_diversity,
        population,
        set_diversity,
        write_generation,
    )
    from robofarm.db.job_rows import JobProgress, JobRow, JobTaskRow, NewJobTask
    from robofarm.db.jobs import (
        cancel_job,
        claim_job,
        claimable_jobs,
        create_job,
        delete_job,
        expire_job_lease,
        get_job,
        job_progress,
        job_samples,
        job_tasks,
        list_jobs,
        posthoc_tasks_of_runs,
        record_job_results,
        release_job_lease,
        renew_job_lease,
        seconds_per_evaluation,
        set_job_status,
        set_job_waiting,
    )
    from robofarm.db.listing import best_so_far_of_runs, list_runs
    from robofarm.db.migration import current_revision, head_revision, migrate
    from robofarm.db.models import (
        JOB_KINDS,
        JOB_STATUSES,
        ROBOT_STATUSES,
        RUN_STATUSES,
        TERMINAL_RUN_STATUSES,
        Base,
        GenerationStat,
        Job,
        JobSample,
        JobTask,
        PopulationMember,
        Robot,
        Run,
        Sample,
        Study,
    )
    from robofarm.db.reads import (
        best_robots,
        dump_run,
        list_robots,
        robot_lineage,
        robot_samples,
        run_progress,
        survived_generations,
    )
    from robofarm.db.retry import RETRIED_ERRORS, is_transient, patience_for, with_retries
    from robofarm.db.robots import (
        add_robots,
        get_robot,
        pending_robots,
        record_result,
        record_results,
        robots_of_generation,
    )
    from robofarm.db.rows import (
        GenerationStats,
        GenerationStatsRow,
        NewRobot,
        RobotResult,
        RobotRow,
        RobotSummary,
        RunRow,
        SampleRow,
        StudyRow,
    )
    from robofarm.db.runs import (
        cancel_run,
        claim_run,
        claimable_runs,
        count_runs,
        create_run,
        delete_run,
        get_run,
        release_lease,
        renew_lease,
        set_run_status,
        set_run_waiting,
    )
    from robofarm.db.sessions import SessionFactory, session_factory
    from robofarm.db.studies import (
        NewStudyRun,
        cancel_study,
        create_study,
        delete_study,
        get_study,
        list_studies,
    )

_HOMES = {
    **dict.fromkeys(("SessionFactory", "session_factory"), "sessions"),
    **dict.fromkeys(("best_so_far_of_runs", "list_runs"), "listing"),
    **dict.fromkeys(
        (
            "DEFAULT_DATABASE_URL",
            "ENV_DATABASE_URL",
            "make_engine",
            "parse_url",
            "resolve_url",
        ),
        "engine",
    ),
    **dict.fromkeys(("NotFoundError", "TransientError"), "errors"),
    **dict.fromkeys(
        (
            "generation_stats",
            "generations_missing_diversity",
            "population",
            "set_diversity",
            "write_generation",
        ),
        "generations",
    ),
    **dict.fromkeys(("JobProgress", "JobRow", "JobTaskRow", "NewJobTask"), "job_rows"),
    **dict.fromkeys(
        (
            "cancel_job",
            "claim_job",
            "claimable_jobs",
            "create_job",
            "delete_job",
            "expire_job_lease",
            "get_job",
            "job_progress",
            "job_samples",
            "job_tasks",
            "list_jobs",
            "posthoc_tasks_of_runs",
            "record_job_results",
            "release_job_lease",
            "renew_job_lease",
            "seconds_per_evaluation",
            "set_job_status",
            "set_job_waiting",
        ),
        "jobs",
    ),
    **dict.fromkeys(("current_revision", "head_revision", "migrate"), "migration"),
    **dict.fromkeys(
        (
            "JOB_KINDS",
            "JOB_STATUSES",
            "ROBOT_STATUSES",
            "RUN_STATUSES",
            "TERMINAL_RUN_STATUSES",
            "Base",
            "GenerationStat",
            "Job",
            "JobSample",
            "JobTask",
            "PopulationMember",
            "Robot",
            "Run",
            "Sample",
            "Study",
        ),
        "models",
    ),
    **dict.fromkeys(
        (
            "best_robots",
            "dump_run",
            "list_robots",
            "robot_lineage",
            "robot_samples",
            "run_progress",
            "survived_generations",
        ),
        "reads",
    ),
    **dict.fromkeys(("RETRIED_ERRORS", "is_transient", "patience_for", "with_retries"), "retry"),
    **dict.fromkeys(
        (
            "add_robots",
            "get_robot",
            "pending_robots",
            "record_result",
            "record_results",
            "robots_of_generation",
        ),
        "robots",
    ),
    **dict.fromkeys(
        (
            "GenerationStats",
            "GenerationStatsRow",
            "NewRobot",
            "RobotResult",
            "RobotRow",
            "RobotSummary",
            "RunRow",
            "SampleRow",
            "StudyRow",
        ),
        "rows",
    ),
    **dict.fromkeys(
        (
            "cancel_run",
            "claim_run",
            "claimable_runs",
            "count_runs",
            "create_run",
            "delete_run",
            "get_run",
            "release_lease",
            "renew_lease",
            "set_run_status",
            "set_run_waiting",
        ),
        "runs",
    ),
    **dict.fromkeys(
        (
            "NewStudyRun",
            "cancel_study",
            "create_study",
            "delete_study",
            "get_study",
            "list_studies",
        ),
        "studies",
    ),
}
"""Each exported name's module, imported the first time the name is asked for (PEP 562):
``robofarm runs`` reads through ``db.listing`` and the Core tables alone, and would pay
for the ORM models and every query module if this package imported them all at once."""


__getattr__ = lazy_exports(__name__, _HOMES, globals())


__all__ = [
    "DEFAULT_DATABASE_URL",
    "ENV_DATABASE_URL",
    "JOB_KINDS",
    "JOB_STATUSES",
    "RETRIED_ERRORS",
    "ROBOT_STATUSES",
    "RUN_STATUSES",
    "TERMINAL_RUN_STATUSES",
    "Base",
    "GenerationStat",
    "GenerationStats",
    "GenerationStatsRow",
    "Job",
    "JobProgress",
    "JobRow",
    "JobSample",
    "JobTask",
    "JobTaskRow",
    "NewJobTask",
    "NewRobot",
    "NewStudyRun",
    "NotFoundError",
    "PopulationMember",
    "Robot",
    "RobotResult",
    "RobotRow",
    "RobotSummary",
    "Run",
    "RunRow",
    "Sample",
    "SampleRow",
    "SessionFactory",
    "Study",
    "StudyRow",
    "TransientError",
    "add_robots",
    "best_robots",
    "best_so_far_of_runs",
    "cancel_job",
    "cancel_run",
    "cancel_study",
    "claim_job",
    "claim_run",
    "claimable_jobs",
    "claimable_runs",
    "count_runs",
    "create_job",
    "create_run",
    "create_study",
    "current_revision",
    "delete_job",
    "delete_run",
    "delete_study",
    "dump_run",
    "expire_job_lease",
    "generation_stats",
    "generations_missing_diversity",
    "get_job",
    "get_robot",
    "get_run",
    "get_study",
    "head_revision",
    "is_transient",
    "job_progress",
    "job_samples",
    "job_tasks",
    "list_jobs",
    "list_robots",
    "list_runs",
    "list_studies",
    "make_engine",
    "migrate",
    "parse_url",
    "patience_for",
    "pending_robots",
    "population",
    "posthoc_tasks_of_runs",
    "record_job_results",
    "record_result",
    "record_results",
    "release_job_lease",
    "release_lease",
    "renew_job_lease",
    "renew_lease",
    "resolve_url",
    "robot_lineage",
    "robot_samples",
    "robots_of_generation",
    "run_progress",
    "seconds_per_evaluation",
    "session_factory",
    "set_diversity",
    "set_job_status",
    "set_job_waiting",
    "set_run_status",
    "set_run_waiting",
    "survived_generations",
    "with_retries",
    "write_generation",
]
