"""The wire contract every tabletalk process shares: keys, schemas, sessions, RPC, liveliness."""
