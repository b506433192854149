# swarmd and sim-autopilot in one image, for docker-compose.yml (`docker compose up`):
#   docker build -t swarmd .
#   docker run --rm swarmd mission validate /app/missions/attack.json
#   docker run --rm --entrypoint sim-autopilot swarmd --help
# Two stages: the build stage installs the project into a virtual environment, the runtime stage
# copies only that environment (no pip cache, no sources, no build leftovers), runs as a non-root
# user, and writes outputs under /data (a volume in compose).
ARG PYTHON_IMAGE=python:3.11-slim

FROM ${PYTHON_IMAGE} AS build
ENV PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PATH=/opt/venv/bin:$PATH
RUN python -m venv /opt/venv
WORKDIR /src
# The runtime dependencies first, from pyproject.toml alone, so that a change to the sources
# reuses this (slow) layer. setuptools cannot build the project without its sources, so the list
# is read with tomllib; the dev extra stays out of the image.
COPY pyproject.toml ./
RUN python -c 'import tomllib; print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]))' \
        > /tmp/requirements.txt \
    && pip install -r /tmp/requirements.txt
# Then the project itself. missions/ is copied too: swarmd/mission/scenarios links to it.
COPY README.md ./
COPY missions ./missions
COPY sim_autopilot ./sim_autopilot
COPY swarmd ./swarmd
# The installed packages' own test suites (scipy's, numpy's, ...: 70 MB) are never run here.
RUN pip install . \
    && find /opt/venv -path '*/site-packages/*' -type d -name tests -prune -exec rm -rf {} + \
    && swarmd --version \
    && sim-autopilot --help > /dev/null

FROM ${PYTHON_IMAGE}
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    MPLBACKEND=Agg
RUN useradd --create-home --uid 10001 --user-group swarmd \
    && install -d -o swarmd -g swarmd /data
COPY --from=build /opt/venv /opt/venv
COPY missions /app/missions
WORKDIR /app
USER swarmd
# Matplotlib's font cache, and the compiled laws (swarmd.core), built once here rather
# than at every container's first figure or first tick.
RUN python -c "import matplotlib.font_manager" \
    && python -c "from swarmd import cache; from swarmd.core.fleet import warm_up; cache.enable(); warm_up()" \
    && swarmd simulate /app/missions/fig12-close.json --out /tmp/warm --no-figures --quiet \
        > /dev/null \
    && rm -rf /tmp/warm
# Where swarmd listens for the vehicles (network k on 14540 + k).
EXPOSE 14540/udp
ENTRYPOINT ["swarmd"]
CMD ["--help"]
