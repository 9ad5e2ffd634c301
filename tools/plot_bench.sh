#!/bin/sh
# The plot of a `tangle bench` folder: correct tubes, micro-recall and total time per scene
# against the number of tubes in the bin, every pipeline of the run in the same three panels
# (side by side on the same scenes) with the paper's published values (Leão et al. 2019,
# Tables 1 and 2, 5 real clouds per count) as a dashed black line, and a caption saying what
# was run.
# Usage: tools/plot_bench.sh BENCH_DIR CAPTION bench_<pipeline>.csv...  -> BENCH_DIR/bench.png
# Reads BENCH_DIR/paper_reference.csv too when present (written by tangle bench).
set -eu
dir=${1:?usage: plot_bench.sh BENCH_DIR CAPTION CSV...}
caption=${2:?usage: plot_bench.sh BENCH_DIR CAPTION CSV...}
shift 2
[ $# -gt 0 ] || { echo "plot_bench.sh: no bench_<pipeline>.csv given" >&2; exit 2; }
for f in "$@"; do [ -f "$f" ] || { echo "plot_bench.sh: $f: no such file" >&2; exit 2; }; done
command -v gnuplot >/dev/null || { echo "plot_bench.sh: gnuplot is not installed" >&2; exit 1; }
ref="$dir/paper_reference.csv"

# Columns of bench_<pipeline>.csv (AggregateToCsv): 1 tube_count, 7 correct, 10 micro_recall,
# 19 total_s (mean per scene).
panel() {  # $1 column, $2 title, $3 yrange, $4 1 = with the paper's values, $5 1 = y = x line
  echo "set title '$2'"
  echo "set ylabel '$2'"
  echo "set yrange $3"
  printf "plot "
  i=1
  for f in $files; do
    name=$(basename "$f" .csv | sed 's/^bench_//')
    printf "'%s' using 1:%s skip 1 with linespoints lw 2 pt 7 ps 0.7 lc %d title '%s', " "$f" "$1" "$i" "$name"
    i=$((i + 1))
  done
  if [ "$4" = 1 ] && [ -f "$ref" ]; then
    printf "'%s' using 1:%s skip 1 with linespoints dt 2 lw 1.5 pt 6 ps 0.8 lc rgb 'black' title 'paper (real clouds)', " "$ref" "$1"
  fi
  if [ "$5" = 1 ]; then
    printf "x with lines dt 3 lc rgb '#999999' title 'all tubes', "
  fi
  echo "1/0 notitle"
}

files="$*"
# The bench's tube counts set the x range of every panel (the paper's values cover 1-10).
counts=$(tail -n +2 "$1" | cut -d, -f1 | sort -n)
xmin=$(echo "$counts" | head -n 1)
xmax=$(echo "$counts" | tail -n 1)
# Two caption lines: what was run, then the machine and date.
caption=$(printf '%s' "$caption" | sed 's/; machine: /\\nmachine: /')
out="$dir/bench.png"
tmp="$dir/.bench.png.tmp.$$"
{
  echo "set terminal pngcairo size 1500,520 font ',10'"
  echo "set output '$tmp'"
  echo "set datafile separator ','"
  echo "set termoption noenhanced"
  echo "set grid"
  echo "set key below font ',9'"
  echo "set xlabel 'tubes in the bin'"
  echo "set xtics 1"
  echo "set xrange [$xmin - 0.5:$xmax + 0.5]"
  printf '%s\n' "set multiplot layout 1,3 title \"tangle bench: $caption\" font ',10'"
  panel 7 "correct tubes per scene" "[0:*]" 1 1
  panel 10 "micro-recall" "[0:1.05]" 0 0
  echo "set logscale y"
  panel 19 "total time per scene [s]" "[*:*]" 1 0
  echo "unset multiplot"
} | gnuplot
mv "$tmp" "$out"
echo "plot_bench.sh: wrote $out"
