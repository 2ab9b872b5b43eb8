# One image for every mecanav service; EXTRAS picks what it carries.
#   Pi:     docker buildx build --platform linux/arm64 --build-arg EXTRAS=pi -t mecanav:pi .
#   laptop: docker buildx build --platform linux/amd64 --build-arg EXTRAS=all -t mecanav:laptop .
FROM python:3.11-slim-bookworm

ARG EXTRAS=all
WORKDIR /opt/mecanav
COPY pyproject.toml README.md ./
COPY mecanav ./mecanav
COPY schemas ./schemas
COPY services ./services
RUN pip install --no-cache-dir ".[${EXTRAS}]"

# Serial ports (dialout) without running as root.
RUN useradd --create-home --groups dialout mecanav
USER mecanav
ENTRYPOINT ["mecanav"]
CMD ["--help"]
