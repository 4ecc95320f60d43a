# exod container image.
#
#   docker build -t exod .
#   docker run --rm --ulimit rtprio=95 --ulimit memlock=-1:-1 exod
#
# The daemon runs as the unprivileged user exo (uid 10001). SCHED_FIFO (prio 80)
# and mlockall then need the rtprio/memlock ulimits above; podman also passes
# --cap-add SYS_NICE,IPC_LOCK on to a non-root user, Docker does not. On kernels
# with CONFIG_RT_GROUP_SCHED (cgroup v1) add --cpu-rt-runtime=N as well. Without
# them exod still runs, locks what the memlock limit allows, and reports
# "rt": false in its summary.
# Raw EtherCAT on a real NIC also needs --network host and CAP_NET_RAW: prefer
# the systemd unit there.
# exod is PID 1 in the container and handles SIGTERM itself (docker stop).
#
# CI without a registry substitutes local images:
#   --build-arg BUILDER=localhost/rust-builder --build-arg BASE=localhost/debian:bookworm
ARG BUILDER=rust:1.95-bookworm
ARG BASE=debian:bookworm-slim

FROM ${BUILDER} AS build
WORKDIR /src
# A workspace makes the "copy manifests first" caching trick fragile; copy it all.
COPY . .
RUN cargo build --release --locked --bin exod --bin exo-supervisor --bin exoctl

FROM ${BASE}
# Fixed numeric IDs: a numeric USER lets runtimes check "not root" without the
# image's /etc/passwd (hadolint DL3066), and bind mounts can be chowned to 10001.
RUN groupadd --gid 10001 exo \
    && useradd --no-log-init --uid 10001 --gid exo --no-create-home \
        --home-dir /var/lib/exo --shell /usr/sbin/nologin exo \
    && install -d -o exo -g exo -m 0750 /var/lib/exo
COPY --from=build /src/target/release/exod /src/target/release/exo-supervisor \
     /src/target/release/exoctl /usr/local/bin/
COPY config/rigs/ /etc/exo/rigs/
USER 10001:10001
WORKDIR /var/lib/exo
# SIGTERM: exod applies the rig's stop behaviour and exits 0 within 200 ms.
STOPSIGNAL SIGTERM
CMD ["exod", "--rig", "/etc/exo/rigs/virtual-elbow.toml", "--law", "pid", \
     "--traj", "sine:joint=elbow,amp_deg=12.5,offset_deg=17.5,freq_hz=0.05"]
