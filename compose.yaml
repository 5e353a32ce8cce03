# One image, one service per process. Clients reach the router at tcp/router:7447.
# Services are added here as they arrive (tests/test_compose.py keeps this file and
# tabletalk/services.py in step, and starts each command below as a local process).
name: tabletalk

x-client: &client
  image: tabletalk:latest
  environment:
    TABLETALK_ROUTER: tcp/router:7447
    MUJOCO_GL: egl
    HF_HUB_OFFLINE: "1"
  depends_on: [router]
  restart: unless-stopped

services:
  router:
    image: tabletalk:latest
    build: .
    command: ["tabletalk", "router", "--listen", "tcp/0.0.0.0:7447"]
    environment:
      TABLETALK_ROUTER: tcp/router:7447
    ports: ["7447:7447"]
    restart: unless-stopped

  sim:
    <<: *client
    command: ["tabletalk", "sim", "--robot", "sim", "--seed", "1"]

  model:
    <<: *client
    command: ["tabletalk", "model"]

  profiles:
    <<: *client
    command: ["tabletalk", "profiles", "--db", "/data/profiles/profiles.db"]
    volumes: ["profiles-db:/data/profiles"]

  assistant:
    <<: *client
    command: ["tabletalk", "assistant"]

  doctor:
    <<: *client
    command: ["tabletalk", "doctor", "--wait", "30"]
    restart: "no"
    profiles: [tools]

  recorder:  # `docker compose --profile tools up recorder`: one rerun recording of the stack
    <<: *client
    command: ["tabletalk", "record", "--rerun", "/data/recordings/run.rrd"]
    volumes: ["./runs/recordings:/data/recordings"]
    restart: "no"
    profiles: [tools]

volumes:
  profiles-db: {}
