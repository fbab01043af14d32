# phforce real-time loop example: one generated controller + the phforce runtime + MuJoCo, in C.
#
#   make                      # build build/rt_loop and export build/planar_elbow_plant.xml
#   make run PERIOD=0.001     # 10 s at 1 ms against MuJoCo, prints latency and jitter
#   make -j4 ROBOT=ur5 BUILD=build-ur5 run PERIOD=0.004   # the UR5 (or jaco2): generated/<robot>,
#                             # its axis-spring plant (build-ur5/ur5_plant.xml); 15 s to build at -j1
#   make ROBOT=ur5 BUILD=build-ur5 SAN="-fsanitize=address,undefined" ...
#   make SPEC=path/to/my_robot.toml BUILD=build-mine run   # your own spec (path relative to this
#                             # folder, or absolute): `phforce derive SPEC --out $(BUILD)/derived
#                             # --reuse` makes (or keeps, while current) the generated C, the robot
#                             # name is read from it ($(BUILD)/derived/spec.mk), and `phforce
#                             # export-plant` writes $(BUILD)/<robot>_plant.xml. SPEC replaces ROBOT
#
# Every runtime/src/*.c is compiled in (controller.c, estimators.c, monitor.c, layout.c (the
# records' layout table), wrench.c (the wrist-sensor path), law_general.c and linalg.c, which
# the kernels-path robots ur5 and jaco2 need: <robot>_model.c calls phf_kernels_law_standard,
# _terms, _energy), as codegen/build.py does for the Python binding.
#
# To embed the controller in your own project, copy this Makefile (or the bundle it makes):
# `make bundle` puts everything the controller needs in $(BUNDLE): include/ (phforce.h,
# <robot>_model.h, <robot>_laws.h: the ONE include folder your code needs) and src/ (the runtime
# and the generated C; src/ may hold private headers of the runtime too). Compile src/*.c with
# -std=c99 -I $(BUNDLE)/include, link with -lm. No other dependency: MuJoCo is only the simulated
# robot of this example.
#
# Variables (override on the command line; EXTRA_CFLAGS: more compiler flags, e.g. -fPIC to link
# the same objects into a shared library as well):
ROBOT      ?= planar_elbow
SPEC       ?=
PHFORCE    ?= ../..
PYTHON     ?= $(PHFORCE)/.venv/bin/python
MUJOCO_DIR ?= $(shell $(PYTHON) -c "import mujoco, os; print(os.path.dirname(mujoco.__file__))")
BUILD      ?= build
CC         ?= cc
OPT        ?= -O2
SAN        ?=
EXTRA_CFLAGS ?=
PERIOD     ?=
DURATION   ?= 10
RUN_ARGS   ?=

STRICT     := -std=c99 -pedantic -Wall -Wextra -Werror

.DEFAULT_GOAL := all
ifneq ($(SPEC),)
# a spec file: derived into $(DERIVED) before anything else (make remakes the included spec.mk,
# then reads this Makefile again with the robot's name; spec.mk is rewritten only when it changes,
# and not looked at again after that restart)
DERIVED    := $(BUILD)/derived
ifeq ($(filter clean,$(MAKECMDGOALS)),)
include $(DERIVED)/spec.mk
endif
GEN        := $(DERIVED)/generated/$(ROBOT)
$(DERIVED)/spec.mk: $(if $(MAKE_RESTARTS),,FORCE)
	$(PYTHON) -m phforce.apps.cli derive $(SPEC) --out $(DERIVED) --reuse
	@$(PYTHON) -c "import json, pathlib, sys; from phforce.core.spec import load_spec; \
	  gen = pathlib.Path(sys.argv[2], 'generated', load_spec(sys.argv[1]).name); \
	  print('override ROBOT :=', json.loads((gen / 'manifest.json').read_text())['robot'])" \
	  $(SPEC) $(DERIVED) > $@.new
	@cmp -s $@.new $@ && rm -f $@.new || mv $@.new $@
else
GEN        := $(PHFORCE)/generated/$(ROBOT)
endif
BUNDLE     := $(BUILD)/phforce_$(ROBOT)
MUJOCO_LIB := $(firstword $(wildcard $(MUJOCO_DIR)/libmujoco.so*))
PLANT      := $(BUILD)/$(ROBOT)_plant.xml
# the generated files its manifest lists, once checked (content and stamps: python -m
# phforce.codegen.manifest, as the Python build does); a file it does not list is not built
ifneq ($(wildcard $(GEN)/manifest.json),)
GEN_FILES  := $(shell $(PYTHON) -m phforce.codegen.manifest $(GEN) || echo PHF_MANIFEST_FAILED)
ifneq ($(filter PHF_MANIFEST_FAILED,$(GEN_FILES)),)
$(error $(GEN) does not match its manifest.json (the line above names the file))
endif
endif
CTRL_SRC   := $(wildcard $(PHFORCE)/runtime/src/*.[ch]) $(filter %.c,$(GEN_FILES))
CTRL_HDR   := $(wildcard $(PHFORCE)/runtime/include/*.h) $(filter %.h,$(GEN_FILES))
CTRL_OBJ   := $(addprefix $(BUILD)/obj/,$(notdir $(patsubst %.c,%.o,$(filter %.c,$(CTRL_SRC)))))
CFLAGS_ALL := $(STRICT) $(OPT) -g $(SAN) $(EXTRA_CFLAGS)

.PHONY: all bundle run clean FORCE
all: $(BUILD)/rt_loop $(PLANT)

# the bundle: one include folder and the sources
bundle: $(BUNDLE)/.stamp
# the list of files, rewritten only when it changes (a file added to the runtime rebuilds)
$(BUNDLE)/files.txt: FORCE
	@mkdir -p $(BUNDLE)
	@echo "$(CTRL_SRC) $(CTRL_HDR)" | cmp -s - $@ || echo "$(CTRL_SRC) $(CTRL_HDR)" > $@
$(BUNDLE)/.stamp: $(CTRL_SRC) $(CTRL_HDR) $(BUNDLE)/files.txt
	@test -f $(GEN)/$(ROBOT)_model.c || (echo "no generated controller in $(GEN)" && false)
	rm -rf $(BUNDLE)/include $(BUNDLE)/src $(BUILD)/obj
	mkdir -p $(BUNDLE)/include $(BUNDLE)/src
	cp $(CTRL_HDR) $(BUNDLE)/include/
	cp $(CTRL_SRC) $(BUNDLE)/src/
	touch $@
FORCE:

# the controller as a static library, strict C99; one object per source (make -j builds them in
# parallel: the 6-DOF arms' generated laws take seconds each)
$(BUILD)/obj/%.o: $(BUNDLE)/.stamp
	@mkdir -p $(BUILD)/obj
	$(CC) $(CFLAGS_ALL) -I $(BUNDLE)/include -c $(BUNDLE)/src/$*.c -o $@
$(BUILD)/libphforce_$(ROBOT).a: $(CTRL_OBJ)
	rm -f $@
	ar rcs $@ $(CTRL_OBJ)

# MuJoCo's headers are not -pedantic clean: they come in with -isystem (their warnings off)
$(BUILD)/rt_loop: main.c $(BUILD)/libphforce_$(ROBOT).a
	@test -n "$(MUJOCO_LIB)" || (echo "no libmujoco in '$(MUJOCO_DIR)': set MUJOCO_DIR" && false)
	$(CC) $(CFLAGS_ALL) -I $(BUNDLE)/include -isystem $(MUJOCO_DIR)/include \
	  -DPHF_ROBOT_MODEL_H='"$(ROBOT)_model.h"' -DPHF_ROBOT_MODEL_FN=$(ROBOT)_model \
	  main.c $(BUILD)/libphforce_$(ROBOT).a $(MUJOCO_LIB) -Wl,-rpath,$(MUJOCO_DIR) -lm -o $@

# python -m phforce.sim.export is `phforce export-plant`; the plant has simulation-only keys of the
# spec that the generated C does not depend on, hence the spec file as a prerequisite
$(PLANT): $(GEN)/manifest.json $(wildcard $(SPEC))
	mkdir -p $(BUILD)
	$(PYTHON) -m phforce.sim.export $(if $(SPEC),$(SPEC),$(ROBOT)) $@

run: all
	$(BUILD)/rt_loop $(PLANT) --duration $(DURATION) $(if $(PERIOD),--period $(PERIOD)) $(RUN_ARGS)

clean:
	rm -rf $(BUILD)
