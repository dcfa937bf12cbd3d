#!/usr/bin/env bash
# Draws a gmap-train run's training curves as PNG next to its log: RUN/curves.png.
# Fine-tuning logs (seg, para) get the total loss and each objective; pre-training logs the
# Chamfer loss; both the learning rate and the gradient norm. Curves are smoothed with a moving
# mean over --window steps (raw values faint behind).
# Usage: scripts/plot_training.sh RUN/log.csv [OUT.png] [WINDOW]     (installs gnuplot-nox)
set -euo pipefail
log=${1:?usage: scripts/plot_training.sh RUN/log.csv [OUT.png] [WINDOW]}
out=${2:-$(dirname "$log")/curves.png}
window=${3:-50}
[[ -f "$log" ]] || { echo "plot_training.sh: $log does not exist; pass a run's log.csv" >&2; exit 1; }
if ! command -v gnuplot > /dev/null; then
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends gnuplot-nox > /dev/null
fi
header=$(head -1 "$log")
col() {  # 1-based column of a header name, empty when absent
  awk -F, -v n="$1" 'NR == 1 { for (i = 1; i <= NF; ++i) if ($i == n) print i }' "$log"
}
rows=$(($(wc -l < "$log") - 1))
((rows >= 2)) || { echo "plot_training.sh: $log has $rows steps; nothing to draw" >&2; exit 1; }
# A moving mean of every column (awk, so gnuplot only draws).
smooth=$(mktemp)
trap 'rm -f "$smooth"' EXIT
awk -F, -v w="$window" 'NR == 1 { print; next } {
    k = (NR - 2) % w; n = (NR - 1 < w) ? NR - 1 : w; line = $1
    for (i = 2; i <= NF; ++i) { s[i] += $i - buf[k, i]; buf[k, i] = $i; line = line "," s[i] / n }
    print line }' "$log" > "$smooth"
plots=()
for name in movable part offset type orientation position state range chamfer; do
  c=$(col "$name")
  [[ -n "$c" ]] && plots+=("'$smooth' using 1:$c with lines lw 2 title '$name'")
done
((${#plots[@]} > 0)) || plots=("'$smooth' using 1:$(col loss) with lines lw 2 title 'loss'")
lr=$(col lr)
gn=$(col grad_norm)
loss=$(col loss)
loss=${loss:-$(col chamfer)}
tmp="$out.tmp.png"
gnuplot <<EOF
set terminal pngcairo size 1400,900 font ",11"
set output '$tmp'
set datafile separator ','
set key outside right
set grid
set multiplot layout 2,2 title "$(basename "$(dirname "$log")"): $rows steps (moving mean over $window)"
set title 'total loss (raw and smoothed)'
set xlabel 'step'
set logscale y
plot '$log' using 1:$loss with lines lc rgb '#cccccc' notitle, \
     '$smooth' using 1:$loss with lines lw 2 lc rgb '#1f77b4' title 'loss'
set title 'objectives (smoothed)'
plot $(IFS=,; echo "${plots[*]}")
unset logscale y
set title 'learning rate'
plot '$log' using 1:$lr with lines lw 2 notitle
set title 'gradient norm (before clipping)'
set logscale y
plot '$log' using 1:$gn with lines lc rgb '#cccccc' notitle, \
     '$smooth' using 1:$gn with lines lw 2 notitle
unset multiplot
EOF
mv "$tmp" "$out"
echo "wrote $out"
