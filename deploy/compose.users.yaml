# Users, roles and quotas (README "Users and permissions") for the compose
# files: the users file as a secret, mounted read-only at /run/secrets/.
#
#   sunfarm user add alice --role submitter --file deploy/users.toml
#   docker compose -f deploy/compose.yaml -f deploy/compose.users.yaml up --build
#
# (users.toml is next to this file, and git ignores it.)
# After editing users.toml, `docker compose kill -s SIGHUP sunfarm` (or wait
# a moment: the server also notices the change) reloads it.
services:
  sunfarm:
    environment:
      SUNFARM_USERS: /run/secrets/users.toml
    secrets:
      - source: users
        target: users.toml

secrets:
  users:
    file: ./users.toml
