#!/usr/bin/env bash
# The replay of a recorded host run through the embedded runtime (Sect. 6.3), as the CTest tests
# run it:
#   replay.sh build-db EPC WORK                 the Crazyflie database (Alg. 6.1) -> WORK/db.json
#   replay.sh host     EPC WORK [--cached]      the runtime built for the host (cc), no QEMU
#   replay.sh qemu     EPC WORK [--cached]      the firmware for the STM32F405 in QEMU
# Each replay exports WORK/db.json (epc explicit-export, recording REPLAY_S seconds of closed
# loop with an adapting c~), builds, runs and checks it (epc explicit-replay-check: every
# controller index equal, every command within 1e-4 of its input range). Exit 0 only if all match.
# With EPC_REPLAY_PROBLEM=FILE the database is a user's own problem file's (runner/
# user_problem.hpp: an (A, B) with no scenario) and its one recording follows setpoints drawn in
# the problem's box.
set -euo pipefail
mode=$1
epc=$2
work=$3
shift 3
cached=""
if [ "${1:-}" = "--cached" ]; then cached="--cached"; fi
src=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
problem=${EPC_REPLAY_PROBLEM:-}
scenario=${problem:-${EPC_REPLAY_SCENARIO:-ch6_crazyflie_line}}
replay_s=${REPLAY_S:-12}
mkdir -p "$work"

if [ "$mode" = build-db ]; then
  "$epc" explicit-build "$scenario" --quiet --out "$work/db.json"
  exit 0
fi

db=${EPC_REPLAY_DB:-$work/db.json}
if [ ! -f "$db" ]; then
  echo "replay: no database $db (the embedded.BuildDatabase test writes it)" >&2
  exit 1
fi
if [ "$mode" = qemu ]; then
  missing=()
  for tool in arm-none-eabi-gcc arm-none-eabi-size qemu-system-arm; do
    command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
  done
  if [ ${#missing[@]} -ne 0 ]; then
    echo "replay: missing ${missing[*]}: install gcc-arm-none-eabi libnewlib-arm-none-eabi" \
      "qemu-system-arm (scripts/install_deps.sh does)" >&2
    exit 1
  fi
fi

# Two recordings: the scenario's line as written (0.5 m/s legs, the thesis's trial) and the same
# line at 0.8 m/s legs, beyond the velocity limit and the database's build speeds: transitions,
# budget-ended searches and safety calls. In both the outer loop adapts c~ with a Luenberger
# observer (u_p = 0: the runtime's safety controller, the unconstrained optimum, then matches
# the host's `lqr`).
learner='control.outer.settings.learner={type: luenberger, luenberger: {gain: 0.2}, filter: {cutoff_hz: 1.0}, compensate: false}'
trials=(line fast)
if [ -n "$problem" ]; then trials=(setpoints); fi
status=0
for trial in "${trials[@]}"; do
out="$work/$mode${cached:+-cached}/$trial"
rm -rf "$out"
mkdir -p "$out"
extra=(--set "$learner")
if [ "$trial" = fast ]; then extra+=(--set 'trajectory.leg_speeds_mps=[0.8, 0.8, 0.8, 0.8, 0.8, 0.8]'); fi
if [ -n "$problem" ]; then extra=(); fi
"$epc" explicit-export "$db" --scenario "$scenario" --out "$out" $cached --replay-s "$replay_s" \
  "${extra[@]}"

inc=(-I"$out" -I"$src/embedded/include" -DEPC_CONFIG_HEADER='"epc_database_config.h"')
if [ "$mode" = host ]; then
  cc -std=c99 -O2 -Wall -Wextra -Wpedantic -Werror "${inc[@]}" \
    "$src/embedded/src/epc_query.c" "$out/epc_database.c" "$src/embedded/host/replay_host_main.c" \
    -lm -o "$out/replay_host"
  "$out/replay_host" "$out"
else
  cflags=(-mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb -O2 -std=c99 -Wall -Wextra
          -Wpedantic -Werror -fno-math-errno -ffunction-sections -fdata-sections)
  fw="$src/embedded/firmware"
  for f in "$src/embedded/src/epc_query.c" "$out/epc_database.c" "$fw/replay_main.c" \
           "$fw/semihost.c" "$fw/startup_stm32f405.c"; do
    arm-none-eabi-gcc "${cflags[@]}" "${inc[@]}" -I"$fw" -c "$f" -o "$out/$(basename "${f%.c}").o"
  done
  arm-none-eabi-gcc "${cflags[@]}" -T "$fw/stm32f405.ld" -nostartfiles --specs=nano.specs \
    -Wl,--gc-sections -Wl,-Map="$out/firmware.map" "$out"/*.o -lm -o "$out/firmware.elf"
  arm-none-eabi-size "$out/firmware.elf" | tee "$out/size_firmware.txt"
  arm-none-eabi-size "$out/epc_database.o" > "$out/size_database.txt"
  arm-none-eabi-size "$out/epc_query.o" > "$out/size_runtime.txt"
  (cd "$out" && timeout 300 qemu-system-arm -machine netduinoplus2 -nographic -monitor none \
    -serial none -semihosting-config enable=on,target=native \
    -icount shift=4,align=off,sleep=off -kernel firmware.elf)
fi
echo "replay ($mode${cached:+, cached}, $trial):"
"$epc" explicit-replay-check "$out" || status=1
done
exit $status
