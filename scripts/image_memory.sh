#!/usr/bin/env bash
# Builds the firmware image for several controller capacities and prints
# flash, static RAM and the worst-case stack high-water mark of each
# (the table in docs/memory.md). Needs what .ci/run installs.
set -euo pipefail
cd "$(dirname "$0")/../firmware/image"
echo "| capacity (neighbours/obstacles) | flash (bytes) | static RAM (bytes) | stack high-water (bytes) | instructions per u_i, full frame | safety filter on it (instructions) |"
echo "|---|---|---|---|---|---|"
for cap in 8,2 32,8 64,8; do
    dir="target/cap-${cap/,/-}"
    for features in "" "--features measure-stack"; do
        # shellcheck disable=SC2086
        FLOCKTUNE_CAPACITY=$cap RUSTC=/usr/bin/rustc RUSTC_BOOTSTRAP=1 /usr/bin/cargo build -q --release --locked \
            $features --target-dir "$dir${features:+-measure}"
    done
    elf="$dir/thumbv7em-none-eabihf/release/flocktune-image"
    flash=$(llvm-size -A "$elf" | awk '$1 ~ /^\.(vector_table|text|rodata)$/ { s += $2 } END { print s }')
    ram=$(llvm-size -A "$elf" | awk '$1 ~ /^\.(data|bss|uninit)$/ { s += $2 } END { print s }')
    report=$(qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -display none -monitor none -serial null \
        -icount shift=0 -semihosting-config enable=on,target=native \
        -kernel "$dir-measure/thumbv7em-none-eabihf/release/flocktune-image")
    grep "^phases" <<<"$report" | sed "s|^|${cap/,//}: |" >&2
    stack=$(sed -n 's/^stack high-water: \([0-9]*\).*/\1/p' <<<"$report")
    instructions=$(sed -n 's/.* \([0-9]*\) instructions per u_i.*/\1/p' <<<"$report")
    filter=$(sed -n 's/^safety filter: \([0-9]*\) instructions.*/\1/p' <<<"$report")
    echo "| ${cap/,//} | $flash | $ram | $stack | $instructions | $filter |"
done
