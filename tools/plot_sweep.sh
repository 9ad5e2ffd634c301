#!/bin/sh
# Plots of `tangle sweep` folders: micro-recall, correct fraction and mean axis error against
# the (first) swept parameter, mean ± std over the scenes of each point (error bars) and the
# min-max range (shaded); one curve per value of a second parameter, and per folder when
# several are given (e.g. the same sweep run with two pipelines: side by side in one figure).
# Parameters in metres are plotted in millimetres. A caption says what was run (spec, scenes,
# seed, pipeline), on which machine, and when the CSV was written.
# Usage: tools/plot_sweep.sh [-o OUT_PREFIX] SWEEP_DIR [SWEEP_DIR...]
#   -> OUT_PREFIX.png and OUT_PREFIX.svg (default: the first SWEEP_DIR/sweep)
# Reads SWEEP_DIR/sweep_summary.csv and sweep.json (written by tangle sweep). Needs gnuplot.
set -eu
prefix=""
if [ "${1:-}" = "-o" ]; then prefix=${2:?plot_sweep.sh: -o needs a prefix}; shift 2; fi
[ $# -gt 0 ] || { echo "usage: plot_sweep.sh [-o OUT_PREFIX] SWEEP_DIR [SWEEP_DIR...]" >&2; exit 2; }
for d in "$@"; do
  [ -f "$d/sweep_summary.csv" ] || { echo "plot_sweep.sh: $d/sweep_summary.csv: no such file" >&2; exit 2; }
done
command -v gnuplot >/dev/null || { echo "plot_sweep.sh: gnuplot is not installed" >&2; exit 1; }
[ -n "$prefix" ] || prefix="$1/sweep"

meta() {  # $1 folder, $2 key of sweep.json (a string or a number)
  sed -n "s/^ *\"$2\": *\"\{0,1\}\([^\",]*\)\"\{0,1\},\{0,1\}$/\1/p" "$1/sweep.json" 2>/dev/null | head -n 1
}

first="$1"
header=$(head -n 1 "$first/sweep_summary.csv")
p1=$(echo "$header" | cut -d, -f2)
p2=$(echo "$header" | cut -d, -f3)
if [ "$p2" = "scenes" ]; then p2=""; off=0; else off=1; fi
# Columns (1-based): point, p1, [p2], scenes, ok, then mean std min max of each metric.
mr=$((5 + off)); cf=$((9 + off)); ae=$((13 + off))

# The swept parameter in the units people think in.
scale=1
case "$p1" in
  sigma_ref_m) xlabel="axial noise σ_ref at 1.2 m [mm] (Zivid One Plus L: 0.3 mm)"; scale=1000 ;;
  noise_sigma_scale) xlabel="axial noise × the sensor preset's" ;;
  sensor_distance_m) xlabel="camera height above the bin floor [m]" ;;
  grazing_start_deg) xlabel="start of the grazing dropout ramp [°]" ;;
  bend_max_deg) xlabel="largest bend of the tubes [°]" ;;
  resolution_scale) xlabel="image resolution × the preset's" ;;
  tube_count) xlabel="tubes in the bin" ;;
  *_m) xlabel="${p1%_m} [mm]"; scale=1000 ;;
  *) xlabel="$p1" ;;
esac
xs=$(tail -n +2 "$first/sweep_summary.csv" | cut -d, -f2 | sort -g)
xmin=$(echo "$xs" | head -n 1)
xmax=$(echo "$xs" | tail -n 1)
xrange=$(awk -v a="$xmin" -v b="$xmax" -v s="$scale" 'BEGIN {
  a *= s; b *= s; pad = (b > a ? (b - a) : (a != 0 ? a : 1)) * 0.04;
  printf "[%g:%g]", a - pad, b + pad }')

caption=""
for d in "$@"; do
  scenes=$(meta "$d" scenes_per_point)
  seed=$(meta "$d" master_seed)
  spec=$(meta "$d" spec)
  pipeline=$(meta "$d" pipeline)
  name=$(meta "$d" name)
  caption="$caption${caption:+; }${name:-sweep} ($pipeline): $spec, ${scenes:-?} scenes per point, seed ${seed:-?}"
done
cpu=$(sed -n 's/^model name[^:]*: *//p' /proc/cpuinfo 2>/dev/null | head -n 1)
when=$(date -u -r "$first/sweep_summary.csv" '+%Y-%m-%d' 2>/dev/null || echo "?")
caption="$caption\\nmean ± std over the scenes (bars), min-max (shaded); ${cpu:-unknown CPU}, $(nproc 2>/dev/null || echo '?') cores; $when"

# One curve per folder and value of the second parameter.
curves=""   # lines: csv<TAB>p2 value or "all"<TAB>title
for d in "$@"; do
  pipeline=$(meta "$d" pipeline)
  csv="$d/sweep_summary.csv"
  if [ -n "$p2" ]; then
    for v in $(tail -n +2 "$csv" | cut -d, -f3 | sort -g -u); do
      title="$p2 = $v"
      [ $# -gt 1 ] && title="$pipeline, $title"
      curves="$curves$csv	$v	$title
"
    done
  else
    curves="$curves$csv	all	${pipeline:-mean}
"
  fi
done

panel() {  # $1 column of the metric's mean (std, min, max follow), $2 title, $3 yrange
  echo "set title '$2'"
  echo "set ylabel '$2'"
  echo "set yrange $3"
  printf "plot "
  i=1
  printf '%s' "$curves" | while IFS='	' read -r csv v title; do
    if [ "$v" = "all" ]; then src="< tail -n +2 '$csv'"; else src="< awk -F, 'NR > 1 && \$3 == $v' '$csv'"; fi
    printf "\"%s\" using (\$2*%s):%d:%d with filledcurves fs transparent solid 0.15 lc %d notitle, " "$src" "$scale" $(($1 + 2)) $(($1 + 3)) "$i"
    printf "\"%s\" using (\$2*%s):%d:%d with yerrorlines lw 1.5 lc %d pt 7 ps 0.6 title '%s', " "$src" "$scale" "$1" $(($1 + 1)) "$i" "$title"
    i=$((i + 1))
  done
  echo "1/0 notitle"
}

plot() {  # $1 terminal, $2 output file (written to a temporary name, then renamed)
  tmp="$(dirname "$2")/.$(basename "$2").tmp.$$"
  {
    echo "set terminal $1"
    echo "set output '$tmp'"
    echo "set datafile separator ','"
    echo "set key below font ',9'"
    echo "set grid"
    echo "set termoption noenhanced"
    echo "set xrange $xrange"
    echo "set xtics format '%g'"
    echo "set ytics format '%g'"
    echo "set xlabel '$xlabel'"
    printf '%s\n' "set multiplot layout 1,3 title \"$caption\" font ',10'"
    panel "$mr" "micro-recall" "[0:1.05]"
    panel "$cf" "correct fraction" "[0:1.05]"
    panel "$ae" "mean axis error [mm]" "[0:*]"
    echo "unset multiplot"
  } | gnuplot
  mv "$tmp" "$2"
}

plot "pngcairo size 1500,500 font ',10'" "$prefix.png"
plot "svg size 1500,500 font 'sans,10'" "$prefix.svg"
echo "plot_sweep.sh: wrote $prefix.png and $prefix.svg"
