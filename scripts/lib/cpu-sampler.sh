#!/usr/bin/env bash
# Samples the machine's CPU time every ~20 ms until killed: one line per sample,
# "EPOCH_US user nice system idle iowait irq softirq steal" (the `cpu` line of /proc/stat, in
# USER_HZ ticks summed over the cores). `plan_latency --cpu FILE` reads it to tell whether slow
# decisions coincide with steal time (the hypervisor running another guest on our vCPUs).
# Builtins only in the loop (no fork per sample): the clock is $EPOCHREALTIME (bash 5), the
# pause a read with a timeout on a descriptor that never has data.
set -u
out=${1:?usage: cpu-sampler.sh OUT_FILE}
exec {never}<> <(:)
exec > "$out"
while :; do
  read -r _ user nice system idle iowait irq softirq steal _ < /proc/stat
  now=${EPOCHREALTIME/[.,]/}
  echo "$now $user $nice $system $idle $iowait $irq $softirq $steal"
  read -r -t 0.02 -u "$never" _ || true
done
