# One image, one service per process. Clients reach the router at tcp/router:7447.
# Services are added here as they arrive (tests/test_compose.py keeps this file and
# tabletalk/services.py in step, and starts each command below as a local process).
name: tabletalk

# Every process joins with its role's credentials (TABLETALK_IDENTITY), which the router
# makes on first start in the shared "auth" volume; the router admits nobody else and lets
# each role reach only its keys (bus/access.py). Port 7447 is published on the host's
# loopback only: open it wider only for hosts you trust.
x-env: &env
  TABLETALK_ROUTER: tcp/router:7447
  TABLETALK_AUTH: /data/auth
  MUJOCO_GL: egl
  HF_HUB_OFFLINE: "1"

x-client: &client
  image: tabletalk:latest
  depends_on: [router]
  restart: unless-stopped
  volumes: ["auth:/data/auth"]

services:
  router:
    image: tabletalk:latest
    build: .
    command: ["tabletalk", "router", "--listen", "tcp/0.0.0.0:7447"]
    environment: {<<: *env, TABLETALK_IDENTITY: router}
    volumes: ["auth:/data/auth"]
    ports: ["127.0.0.1:7447:7447"]
    restart: unless-stopped

  sim:
    <<: *client
    command: ["tabletalk", "sim", "--robot", "sim", "--seed", "1"]
    environment: {<<: *env, TABLETALK_IDENTITY: sim}

  # a fleet: `docker compose --profile fleet up` adds robots r2..r4 beside "sim", all served
  # by the one model host (`tabletalk ask --robot r3 ...`); copy a block for each robot more
  sim-r2:
    <<: *client
    command: ["tabletalk", "sim", "--robot", "r2", "--seed", "1"]
    environment: {<<: *env, TABLETALK_IDENTITY: sim}
    profiles: [fleet]

  sim-r3:
    <<: *client
    command: ["tabletalk", "sim", "--robot", "r3", "--seed", "1"]
    environment: {<<: *env, TABLETALK_IDENTITY: sim}
    profiles: [fleet]

  sim-r4:
    <<: *client
    command: ["tabletalk", "sim", "--robot", "r4", "--seed", "1"]
    environment: {<<: *env, TABLETALK_IDENTITY: sim}
    profiles: [fleet]

  model:
    <<: *client
    command: ["tabletalk", "model"]
    environment: {<<: *env, TABLETALK_IDENTITY: model}

  profiles:
    <<: *client
    command: ["tabletalk", "profiles", "--db", "/data/profiles/profiles.db"]
    environment: {<<: *env, TABLETALK_IDENTITY: profiles}
    volumes: ["auth:/data/auth", "profiles-db:/data/profiles"]

  assistant:
    <<: *client
    command: ["tabletalk", "assistant"]
    environment: {<<: *env, TABLETALK_IDENTITY: assistant}

  doctor:
    <<: *client
    command: ["tabletalk", "doctor", "--wait", "30"]
    environment: {<<: *env, TABLETALK_IDENTITY: admin}
    restart: "no"
    profiles: [tools]

  recorder:  # `docker compose --profile tools up recorder`: one rerun recording of the stack
    <<: *client
    command: ["tabletalk", "record", "--rerun", "/data/recordings/run.rrd"]
    environment: {<<: *env, TABLETALK_IDENTITY: recorder}
    volumes: ["auth:/data/auth", "./runs/recordings:/data/recordings"]
    restart: "no"
    profiles: [tools]

volumes:
  auth: {}
  profiles-db: {}
