# One image for every tabletalk process; compose.yaml picks the command.
FROM python:3.11-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends libegl1 libgl1 libgles2 \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /app
ENV MUJOCO_GL=egl HF_HUB_OFFLINE=1 PYTHONUNBUFFERED=1
RUN pip install --no-cache-dir torch==2.13.0
COPY . .
RUN pip install --no-cache-dir .
CMD ["tabletalk", "up", "--headless"]
