#!/bin/sh
# The plot of a `tangle bench --clear` folder: per row of clear_bench.csv (spec, policy,
# pipeline, motion) the single-tube success rate, the fraction of tubes cleared and the entangled-pick
# rate side by side with the goals (success >= 0.8, clearance >= 0.9) as dashed lines,
# and beside it what every pick of the row ended as (success, entangled, dropped, missed /
# wrong tube / no grasp) as stacked bars; a caption saying what was run.
# Usage: tools/plot_clear_bench.sh BENCH_DIR CAPTION  -> BENCH_DIR/clear_bench.png
set -eu
dir=${1:?usage: plot_clear_bench.sh BENCH_DIR CAPTION}
caption=${2:?usage: plot_clear_bench.sh BENCH_DIR CAPTION}
csv="$dir/clear_bench.csv"
[ -f "$csv" ] || { echo "plot_clear_bench.sh: $csv: no such file" >&2; exit 2; }
command -v gnuplot >/dev/null || { echo "plot_clear_bench.sh: gnuplot is not installed" >&2; exit 1; }

# Columns of clear_bench.csv (ClearBenchCsv): 1 spec, 2 policy, 3 pipeline, 6 picks,
# 7 successful, 8 entangled, 11 success_rate, 13 entangled_rate, 14 clearance, 17 dropped,
# 18 missed, 19 wrong tube, 20 no grasp, 22 motion. The label names the spec only when there are
# several, and the motion when it is not the straight lift.
data="$dir/.clear_bench.dat.$$"
out="$dir/clear_bench.png"
tmp="$dir/.clear_bench.png.tmp.$$"
trap 'rm -f "$data" "$tmp"' EXIT
specs=$(tail -n +2 "$csv" | cut -d, -f1 | sort -u | wc -l)
tail -n +2 "$csv" | awk -F, -v specs="$specs" '{
  label = (specs > 1 ? $1 "\\n" : "") $2 (NF > 21 && $22 != "straight" ? " " $22 : "") \
          (NF > 2 ? "\\n" $3 : "")
  printf "\"%s\" %s %s %s %s %s %s %s\n", label, $11, $14, $13, $7, $8, $17, $18 + $19 + $20
}' > "$data"
rows=$(wc -l < "$data")
[ "$rows" -gt 0 ] || { echo "plot_clear_bench.sh: $csv has no rows" >&2; exit 2; }
caption=$(printf '%s' "$caption" | sed 's/; machine: /\\nmachine: /')
bars() {  # column title colour, ... -> one gnuplot plot command over $data, labels from column 1
  printf "plot "
  sep=""
  while [ $# -ge 3 ]; do
    printf "%s'%s' using %s:xtic(1) title '%s' lc rgb '%s'" "$sep" "$data" "$1" "$2" "$3"
    sep=", "
    shift 3
  done
  echo
}
width=$((500 + 90 * rows))
{
  echo "set terminal pngcairo size $((2 * width)),560 font ',10'"
  echo "set output '$tmp'"
  echo "set termoption noenhanced"
  echo "set style data histograms"
  echo "set style fill solid 0.85 border -1"
  echo "set boxwidth 0.85"
  echo "set grid ytics"
  echo "set key above font ',9'"
  echo "set bmargin 4"
  echo "set xtics font ',9'"
  printf '%s\n' "set multiplot layout 1,2 title \"tangle bench --clear: $caption\" font ',10'"
  echo "set title 'rates over all picks and tubes of a row'"
  echo "set style histogram clustered gap 1"
  echo "set yrange [0:1.05]"
  echo "set ylabel 'fraction'"
  echo "set arrow 1 from graph 0, first 0.8 to graph 1, first 0.8 nohead dt 2 lw 1.5 lc rgb '#1b7837'"
  echo "set arrow 2 from graph 0, first 0.9 to graph 1, first 0.9 nohead dt 3 lw 1.5 lc rgb '#2166ac'"
  echo "set label 1 'goal: success 0.8' at graph 0.01, first 0.775 font ',8' tc rgb '#1b7837'"
  echo "set label 2 'goal: cleared 0.9' at graph 0.01, first 0.925 font ',8' tc rgb '#2166ac'"
  bars 2 'single-tube success' '#1b7837' 3 'tubes cleared' '#2166ac' 4 'entangled picks' '#d6604d'
  echo "unset arrow 1; unset arrow 2; unset label 1; unset label 2"
  echo "set title 'what the picks ended as'"
  echo "set style histogram rowstacked"
  echo "set yrange [0:*]"
  echo "set ylabel 'picks'"
  bars 5 success '#1b7837' 6 entangled '#d6604d' 7 dropped '#f4a582' \
    8 'missed, wrong tube or no grasp' '#999999'
  echo "unset multiplot"
} | gnuplot
mv "$tmp" "$out"
echo "plot_clear_bench.sh: wrote $out"
