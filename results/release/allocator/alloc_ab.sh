#!/bin/bash
# pairs of ft_time.py runs (2 at a time, like the grid) under each allocator setting
cd "$(dirname "$0")/../../.."
export PYTHONPATH=src
declare -A ENVS
ENVS[plain]=""
ENVS[tunables]="GLIBC_TUNABLES=glibc.malloc.mmap_threshold=134217728:glibc.malloc.trim_threshold=268435456:glibc.malloc.top_pad=67108864"
ENVS[jemalloc]="LD_PRELOAD=/usr/lib/x86_64-linux-gnu/libjemalloc.so.2"
ENVS[tcmalloc]="LD_PRELOAD=/usr/lib/x86_64-linux-gnu/libtcmalloc_minimal.so.4"
for round in ${ROUNDS:-1}; do
for k in ${KINDS:-plain tunables jemalloc tcmalloc}; do
  e=${ENVS[$k]}
  ( env $e /usr/bin/time -f "%e s wall %S sys %U user" .venv/bin/python results/release/allocator/ft_time.py ${N:-3} > /tmp/ab_$k.1 2>&1 & env $e /usr/bin/time -f "%e s wall %S sys %U user" .venv/bin/python results/release/allocator/ft_time.py ${N:-3} > /tmp/ab_$k.2 2>&1; wait )
  echo "== $k round $round"; cat /tmp/ab_$k.1 /tmp/ab_$k.2 | grep -E "^ft|params|wall"
done; done
