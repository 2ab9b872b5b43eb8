# One image for every mecanav service; EXTRAS picks what it carries, the
# target whether it carries the firmware host library the simulator steps.
#   Pi:     docker buildx build --platform linux/arm64 --target app --build-arg EXTRAS=pi -t mecanav:pi .
#   laptop: docker buildx build --platform linux/amd64 --target app --build-arg EXTRAS=all -t mecanav:laptop .
#   sim:    docker buildx build --target sim --build-arg EXTRAS=all -t mecanav:sim .

# The Due's firmware built for the host (make -C firmware lib): the simulator
# runs the real firmware in lock-step with the simulated wheels.
FROM python:3.11-slim-bookworm AS firmware
RUN apt-get update \
    && apt-get install -y --no-install-recommends g++ make \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY firmware ./firmware
RUN make -C firmware lib

FROM python:3.11-slim-bookworm AS app
ARG EXTRAS=all
WORKDIR /opt/mecanav
COPY pyproject.toml README.md ./
COPY mecanav ./mecanav
COPY schemas ./schemas
COPY services ./services
COPY config ./config
RUN pip install --no-cache-dir ".[${EXTRAS}]"
# Serial ports (dialout) without running as root.
RUN useradd --create-home --groups dialout mecanav
USER mecanav
ENTRYPOINT ["mecanav"]
CMD ["--help"]

FROM app AS sim
COPY --from=firmware /src/firmware/build/libmecanav_fw.so /opt/mecanav/lib/libmecanav_fw.so
ENV MECANAV_FW_LIB=/opt/mecanav/lib/libmecanav_fw.so
