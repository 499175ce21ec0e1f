# The example murals. `make demo` plans every section of the harbour mural (in parallel with
# -j) and renders a proof of the whole wall; each section can also be made on its own:
#   make -C examples/harbour/left            # plan.json, summary.json, preview.png, patch-plan.json
#   make -C examples/harbour/left fly        # fly the plan (FLY_ARGS: the vehicle link, --flight N)
# Everything goes to out/ at the repository root.
BIN ?= $(abspath $(CURDIR)/../target/release)
OUT ?= $(abspath $(CURDIR)/../out)
SECTIONS := harbour/left harbour/right
export BIN

.PHONY: demo sections $(SECTIONS) fly fly-demo clean

demo: sections $(OUT)/harbour/proof.png fly-demo

# The demo flight: the left section's first flight flown by fly in the simulator at 5x; the
# painted wall, paint log, state, flight log and score land in out/harbour/left/flown-1/.
fly-demo: harbour/left
	$(MAKE) -C harbour/left OUT=$(OUT)/harbour/left sim-fly FLIGHT=1

sections: $(SECTIONS)

$(SECTIONS):
	$(MAKE) -C $@ OUT=$(OUT)/$@

# The artist's proof: the whole wall straight from the SVG, before it is cut into sections, in
# true colour as it will be painted (preview --proof).
$(OUT)/harbour/proof.png: harbour/art.svg $(BIN)/svg2paths $(BIN)/preview
	mkdir -p $(OUT)/harbour
	$(BIN)/svg2paths --font-dir fonts --width 12 --origin 1,1 --wall 14,8 --background '#f2efe9' $< \
	  | $(BIN)/preview --proof --png $@

# Flying the demo: `make -C examples fly` flies each section's plan in turn (against the
# simulator when FLY_ARGS points fly at it; `sim` is in target/release).
fly: sections
	for s in $(SECTIONS); do $(MAKE) -C $$s OUT=$(OUT)/$$s fly; done

clean:
	rm -rf $(addprefix $(OUT)/,$(SECTIONS)) $(OUT)/harbour/proof.png $(OUT)/harbour/proof.svg
	rm -rf $(OUT)/harbour/.muralist-*
