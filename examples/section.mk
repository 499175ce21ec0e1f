# The pipeline for one section of a mural, shared by every section's Makefile.
#
# A section Makefile (examples/<mural>/<section>/Makefile) sets
#   ART          the artwork, relative to the section folder (e.g. ../art.svg)
#   SECTION      which part of the art: svg2paths selection flags (e.g. --layer left)
#   OUT          where its files go (default: out/<mural>/<section> at the repository root)
# and may override any *_ARGS below; then it includes this file.
#
# One file per stage, so make re-runs only the stages downstream of what changed:
#   art.svg -> paths.json -> corners.json -> filled.json -> sorted.json -> extended.json
#           -> plan.json + summary.json -> preview.png
#   plan.json + bad.txt -> patch.json -> patch-extended.json -> patch-plan.json + patch-summary.json
#   plan.json + bad.txt -> repaint.json -> repaint-extended.json -> repaint-plan.json + repaint-summary.json
# A stage also re-runs when its tool is rebuilt or its *_ARGS change (each stage depends on a
# small file holding its arguments, rewritten only when they differ).

HERE := $(dir $(abspath $(lastword $(MAKEFILE_LIST))))
ROOT := $(abspath $(HERE)..)
BIN ?= $(ROOT)/target/release
FONTS ?= $(HERE)fonts
OUT ?= $(ROOT)/out/$(notdir $(abspath ..))/$(notdir $(CURDIR))
BAD ?= bad.txt

# The wall: a 14 m x 8 m wall, the art 12 m wide with its bottom-left corner 1 m right and 1 m
# up, the wall frame's origin on the ground; the wall is off-white (the eraser's colour).
SVG2PATHS_ARGS ?= --width 12 --origin 1,1 --wall 14,8 --origin-height 0 --background '\#f2efe9'
CORNERS_ARGS ?=
INFILL_ARGS ?= --cap-width 0.1 --overlap 0.2
SORT_ARGS ?= --from bottom
EXTEND_ARGS ?= --min-height 0.5
# The drone and the can: a hexacopter with 10 min usable on a battery, 1.5 min held back; a
# 400 ml can holds ~300 g of usable paint.
SPRAY_ARGS ?= --flight-minutes 10 --reserve-minutes 1.5 --can-grams 300 --latency 0.15
ERASE_ARGS ?= --margin 0.03
PREVIEW_ARGS ?= --px-per-m 100

.PHONY: all plan preview patch repaint fly sim-fly clean
.DELETE_ON_ERROR:

all: $(OUT)/plan.json $(OUT)/summary.json $(OUT)/preview.png $(OUT)/patch-plan.json $(OUT)/repaint-plan.json
plan: $(OUT)/plan.json
preview: $(OUT)/preview.png
patch: $(OUT)/patch-plan.json
repaint: $(OUT)/repaint-plan.json

# Remembers each stage's arguments in $(OUT)/.args/NAME, rewritten (while make reads this file)
# only when the value differs, so a stage depends on its arguments like on any input file and
# `make -q` still tells whether everything is up to date.
ARG_VARS := SECTION SVG2PATHS_ARGS CORNERS_ARGS INFILL_ARGS SORT_ARGS EXTEND_ARGS SPRAY_ARGS \
  ERASE_ARGS PREVIEW_ARGS
same = $(and $(findstring x$1,x$2),$(findstring x$2,x$1))
$(shell mkdir -p $(OUT)/.args)
$(foreach v,$(ARG_VARS),$(if $(and $(wildcard $(OUT)/.args/$v),$(call same,$(file <$(OUT)/.args/$v),$($v))),,$(file >$(OUT)/.args/$v,$($v))))

$(OUT)/paths.json: $(ART) $(BIN)/svg2paths $(OUT)/.args/SVG2PATHS_ARGS $(OUT)/.args/SECTION
	$(BIN)/svg2paths --font-dir $(FONTS) $(SVG2PATHS_ARGS) $(SECTION) $< -o $@

$(OUT)/corners.json: $(OUT)/paths.json $(BIN)/split-corners $(OUT)/.args/CORNERS_ARGS
	$(BIN)/split-corners $(CORNERS_ARGS) $< -o $@

$(OUT)/filled.json: $(OUT)/corners.json $(BIN)/infill $(OUT)/.args/INFILL_ARGS
	$(BIN)/infill $(INFILL_ARGS) $< -o $@

$(OUT)/sorted.json: $(OUT)/filled.json $(BIN)/sort-paths $(OUT)/.args/SORT_ARGS
	$(BIN)/sort-paths $(SORT_ARGS) $< -o $@

$(OUT)/extended.json: $(OUT)/sorted.json $(BIN)/extend-paths $(OUT)/.args/EXTEND_ARGS
	$(BIN)/extend-paths $(EXTEND_ARGS) $< -o $@

# plan-spray writes both files in one run (a grouped target: GNU make 4.3 or later).
$(OUT)/plan.json $(OUT)/summary.json &: $(OUT)/extended.json $(BIN)/plan-spray $(OUT)/.args/SPRAY_ARGS
	$(BIN)/plan-spray $(SPRAY_ARGS) --json-summary $(OUT)/summary.json $< -o $(OUT)/plan.json

$(OUT)/preview.png: $(OUT)/plan.json $(BIN)/preview $(OUT)/.args/PREVIEW_ARGS
	$(BIN)/preview $(PREVIEW_ARGS) --png $@ $< -o $(OUT)/preview.svg

# Eraser patches for what came out wrong, planned like any other plan.
$(OUT)/patch.json: $(OUT)/plan.json $(BAD) $(BIN)/erase $(OUT)/.args/ERASE_ARGS
	$(BIN)/erase $(ERASE_ARGS) --segments $(BAD) $< -o $@

$(OUT)/patch-extended.json: $(OUT)/patch.json $(BIN)/extend-paths $(OUT)/.args/EXTEND_ARGS
	$(BIN)/extend-paths $(EXTEND_ARGS) $< -o $@

$(OUT)/patch-plan.json $(OUT)/patch-summary.json &: $(OUT)/patch-extended.json $(BIN)/plan-spray $(OUT)/.args/SPRAY_ARGS
	$(BIN)/plan-spray $(SPRAY_ARGS) --json-summary $(OUT)/patch-summary.json $< -o $(OUT)/patch-plan.json

# Once the patch is dry: the wrong segments painted again, exactly as planned, in their colours.
$(OUT)/repaint.json: $(OUT)/plan.json $(BAD) $(BIN)/erase
	$(BIN)/erase --repaint --segments $(BAD) $< -o $@

$(OUT)/repaint-extended.json: $(OUT)/repaint.json $(BIN)/extend-paths $(OUT)/.args/EXTEND_ARGS
	$(BIN)/extend-paths $(EXTEND_ARGS) $< -o $@

$(OUT)/repaint-plan.json $(OUT)/repaint-summary.json &: $(OUT)/repaint-extended.json $(BIN)/plan-spray $(OUT)/.args/SPRAY_ARGS
	$(BIN)/plan-spray $(SPRAY_ARGS) --json-summary $(OUT)/repaint-summary.json $< -o $(OUT)/repaint-plan.json

# Flying: `fly` flies the plan (until it is built, this only says what it would fly).
# PLAN=patch-plan.json flies the eraser patch instead, PLAN=repaint-plan.json the repaint; FLY_ARGS are passed to fly as they are
# (which flight of the summary, the vehicle link or the simulator's address).
PLAN ?= plan.json
SUMMARY = $(OUT)/$(patsubst %plan.json,%summary.json,$(PLAN))
FLY_ARGS ?=
fly: $(OUT)/$(PLAN)
	@if [ -x $(BIN)/fly ]; then \
	  echo $(BIN)/fly $(FLY_ARGS) $<; \
	  $(BIN)/fly $(FLY_ARGS) $<; \
	else \
	  echo "fly is not built yet: $< is ready; its flights are in its \`flights\`$(if $(wildcard $(SUMMARY)), and in $(SUMMARY))"; \
	fi

# Flying flight FLIGHT of the plan in the simulator, SPEEDUP times faster than real time (the
# autopilot booted, the can of the flight's colour): the painted wall (wall.png), the paint log,
# fly's state file and MCAP flight log, and score's table (score.json, the table on stderr), in
# $(OUT)/flown-FLIGHT/. 5 times: at 10, fly's 50 Hz loop in real time starved on a busy 2-core
# machine (fixes 166 ms old, a pass broken off, the guard on the wall), which a real flight,
# at 1, never asks of it.
FLIGHT ?= 1
SPEEDUP ?= 5
SIM_PORT ?= 14571
FLOWN = $(OUT)/flown-$(FLIGHT)
sim-fly: $(OUT)/$(PLAN) $(BIN)/fly $(BIN)/sim $(BIN)/score
	rm -rf $(FLOWN) && mkdir -p $(FLOWN)
	eval "$$(python3 $(HERE)flight_info.py $< $(FLIGHT))"; \
	$(BIN)/sim --listen udpin:127.0.0.1:$(SIM_PORT) --uptime 60 --speedup $(SPEEDUP) --duration 7200 \
	  --start $$START --color $$COLOUR --cap $$CAP --valve-latency $$LATENCY --plan $< --wall-png $(FLOWN)/wall.png --px-per-m 100 \
	  --paint-log $(FLOWN)/paint.jsonl --summary-json $(FLOWN)/sim-summary.json --exit-on-disarm \
	  2> $(FLOWN)/sim.log & sim=$$!; \
	$(BIN)/fly $< --connect udpout:127.0.0.1:$(SIM_PORT) --flight $(FLIGHT) --yes \
	  --state $(FLOWN)/state.json --log $(FLOWN)/flight.mcap $(FLY_ARGS) || { kill $$sim; exit 1; }; \
	wait $$sim; \
	$(BIN)/score $< --flight $(FLIGHT) --paint-log $(FLOWN)/paint.jsonl -o $(FLOWN)/score.json

clean:
	rm -rf $(OUT)
