# PostgreSQL where no image registry answers: Debian's postgresql-15 on the base that
# scripts/images makes from Debian's archive, with the upstream image's conventions that
# docker-compose.yml relies on (POSTGRES_USER, POSTGRES_DB, POSTGRES_PASSWORD_FILE, data in
# /var/lib/postgresql/data, pg_isready on the PATH).
ARG BASE=robofarm-base:bookworm
FROM ${BASE}
RUN apt-get update \
    && apt-get install -y --no-install-recommends postgresql-15 \
    && rm -rf /var/lib/apt/lists/* \
    && mkdir -p /var/lib/postgresql/data \
    && chown -R postgres:postgres /var/lib/postgresql /var/run/postgresql
COPY postgres-entrypoint /usr/local/bin/postgres-entrypoint
ENV PATH=/usr/lib/postgresql/15/bin:$PATH PGDATA=/var/lib/postgresql/data
USER postgres
EXPOSE 5432
STOPSIGNAL SIGINT
ENTRYPOINT ["postgres-entrypoint"]
