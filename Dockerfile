# ExpressGesture HTTP service.
#
#   docker build -t expressgesture .
#   docker run -p 8080:8080 expressgesture
#
# Build stage: the release binary, stripped (symbols are not needed at run time and are most of
# its size). `target/` lives in a build cache (BuildKit, buildah), so a rebuild after a source
# change recompiles only what changed; the binary is copied out of the cache in the same step.
FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN --mount=type=cache,target=/src/target \
    cargo build --release --locked --bin expressgesture \
 && strip target/release/expressgesture \
 && cp target/release/expressgesture /usr/local/bin/expressgesture

# Runtime stage: Debian slim, the binary and a non-root user. The default database and model are
# compiled into the binary (`--db @builtin`, `--model @builtin`), so no data files sit beside it;
# only the licence (the project's, which the generated default database is under) is copied. No RUN steps here, so the image holds
# nothing but what is copied in.
FROM debian:bookworm-slim
COPY --from=build /usr/local/bin/expressgesture /usr/local/bin/expressgesture
COPY LICENSE-MIT LICENSE-APACHE /usr/share/doc/expressgesture/
WORKDIR /srv/expressgesture
# A numeric uid needs no passwd entry and cannot be mistaken for root by any runtime.
USER 10001:10001
ENV EXPRESSGESTURE_ADDR=0.0.0.0:8080
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=3s --start-period=10s --retries=3 \
  CMD ["expressgesture", "probe", "http://127.0.0.1:8080/readyz"]
# Exec form: the service itself receives SIGTERM and drains gracefully.
ENTRYPOINT ["expressgesture"]
CMD ["serve"]
