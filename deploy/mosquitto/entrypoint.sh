#!/bin/sh
# The compose broker's entrypoint: writes mosquitto.conf's password file from the environment
# (hashed by mosquitto_passwd) at every start, then runs the command (mosquitto). No password
# is ever committed or baked into an image. MOSQUITTO_PASSWORD_FILE moves the file (the
# integration test puts it in a temporary folder).
set -eu

: "${MQTT_SWARMD_PASSWORD:?set MQTT_SWARMD_PASSWORD (the swarmd user's password; see .env.example)}"
: "${MQTT_OPERATOR_PASSWORD:?set MQTT_OPERATOR_PASSWORD (the operator user's password; see .env.example)}"
passwd_file="${MOSQUITTO_PASSWORD_FILE:-/mosquitto/secrets/passwd}"

mkdir -p "$(dirname "$passwd_file")"
rm -f "$passwd_file"
(umask 077 && : > "$passwd_file")
mosquitto_passwd -b "$passwd_file" swarmd "$MQTT_SWARMD_PASSWORD"
mosquitto_passwd -b "$passwd_file" operator "$MQTT_OPERATOR_PASSWORD"

# Started as root, mosquitto drops to its own user before it reads the file.
if [ "$(id -u)" = 0 ] && id mosquitto > /dev/null 2>&1; then
    chown mosquitto:mosquitto "$passwd_file"
fi

exec "$@"
