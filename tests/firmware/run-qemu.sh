#!/bin/sh
# Run a firmware image under QEMU with semihosting; the image's exit status
# is QEMU's. -icount shift=0 makes time count instructions (1 ns each), so
# SysTick readings are deterministic; the timeout turns a lockup into a
# failure.
set -eu
elf="$1"
case "${FIRMWARE_MACHINE:-m7}" in
  m7)  machine="mps2-an500"; cpu="cortex-m7" ;;
  m4f) machine="mps2-an386"; cpu="cortex-m4" ;;
  *) echo "FIRMWARE_MACHINE must be m7 or m4f, not '${FIRMWARE_MACHINE}'" >&2; exit 2 ;;
esac
exec timeout "${FIRMWARE_TIMEOUT:-120}" qemu-system-arm \
  -machine "$machine" -cpu "$cpu" \
  -display none -monitor none -serial none \
  -semihosting-config enable=on,target=native \
  -icount shift=0 \
  -kernel "$elf"
