# Cooperative aerial manipulation: model -> generated C -> compiled library -> runtime.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
# make's built-in default for CC is cc: take gcc unless CC was given (environment or command)
ifeq ($(origin CC),default)
CC     := gcc
endif
# Flags chosen by measurement (docs/performance.md). The library is compiled on the machine
# that runs it, so -march=native is safe; -ffp-contract=off keeps it from fusing multiply-adds,
# so results are the same bits with or without it. -fvisibility=hidden with CasADi's export
# macro lets the compiler inline CasADi's helpers (casadi_sq, ...) instead of calling them
# through the PLT. -O2 for the loop; -O1 for the records (one file per plant, run once per
# recorded sample, off the hot loop: 8 s instead of 16-18 s of compile each, measured) and
# the one-line metadata file.
NATIVE := $(shell $(CC) -march=native -E -x c /dev/null >/dev/null 2>&1 && echo -march=native)
CFLAGS ?= -std=c99 -fPIC -Wall -Wextra -Werror $(NATIVE) -ffp-contract=off -fno-math-errno \
	-fvisibility=hidden -DGCC_HASCLASSVISIBILITY
OPT    ?= -O2
OPT_COLD ?= -O1
GEN    ?= generated
BUILD  := $(GEN)/build
SOURCES = $(sort $(wildcard $(GEN)/*.c))
OBJECTS = $(patsubst $(GEN)/%.c,$(BUILD)/%.o,$(SOURCES))
COLD    = $(BUILD)/acm_meta.o $(filter $(BUILD)/acm_records_%.o,$(OBJECTS))
# objects are rebuilt when the compiler or its flags change
FLAGS_STAMP := $(BUILD)/.flags
FLAGS_LINE := $(CC) $(CFLAGS) $(OPT) (and $(OPT_COLD) for $(notdir $(COLD)))


.PHONY: help venv codegen team team-build batch-build adjoint-build lib check-cc test run animate bench compare docs-compare main-lib lint mutate clean FORCE \
	sil sil-build mcu mcu-toolchain

help:
	@echo "make venv     create $(VENV) and install the project with its test tools"
	@echo "make codegen  regenerate generated/*.c + manifest.json and compile generated/libacm.so"
	@echo "              (and the team libraries generated/team/KIND-nN/ listed in TEAMS, and the"
	@echo "              gradient libraries generated/adjoint/FAMILY/ listed in ADJOINTS)"
	@echo "make team AGENTS=N KIND=team_load_aware|team  a team library of N agents (2 to 8)"
	@echo "make test     run the test suite (after codegen)"
	@echo "make run      the paper scenario end to end; figures and replay.html in out/paper/"
	@echo "make animate  the paper run as a video, out/paper/animation.mp4 (RUN=DIR: another run)"
	@echo "make bench    speed benchmark"
	@echo "make compare  fly the paper's, the load-aware and the geometric controllers side by side;"
	@echo "              tables and figure in out/compare/"
	@echo "make docs-compare  the same, written over docs/comparison.md and its figure"
	@echo "make sil      the packaged C controller flying the plant in C, against the runtime"
	@echo "make mcu      cross-compile the controller package for a Cortex-M7: sizes and stack"
	@echo "              (asks before installing the cross compiler; INSTALL=yes: without asking)"
	@echo "make lint     ruff check + format check"
	@echo "make mutate   plant each listed bug in symbolic/, regenerate, test: every one must be killed"

$(VENV)/.installed: pyproject.toml
	@echo "installing the project and its test tools into $(VENV) (pip, about a minute) ..."
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	@touch $@

venv: $(VENV)/.installed

codegen: $(VENV)/.installed
	@echo "generating the C from symbolic/ (about 20 s; nothing to do when it is up to date) ..."
	$(PY) -m codegen --if-stale
	@$(MAKE) --no-print-directory -j2 lib $(addprefix teamlib-,$(TEAMS)) $(addprefix adjointlib-,$(ADJOINTS))

# The team libraries (N agents, any rigid payload), one folder per family and size: those the
# scenarios in scenarios/team/ fly, and N = 2 for the tests against the paper's swinging
# plant. Another is built on first use by the runtime (runtime/core/library.py: team_library).
#: a fresh clone's make run, measured (README: Set up)
RUN_SECONDS := 90
TEAMS ?= team_load_aware-3 team_load_aware-4 team_load_aware-6 team_load_aware-2 team-2
AGENTS ?= 3
KIND ?= team_load_aware
# a team's records (one file of 1-3 MB) at -O1, as the main library's: at -O0 they compile
# in half the time (5 s against 12 s for four agents) but took 21 % of a four-agent run's
# samples against 10 % (perf), and a campaign of the four-agent box ran 15 % slower, measured
OPT_TEAM_RECORDS ?= -O1
team: $(VENV)/.installed
	@$(MAKE) --no-print-directory -j2 team-build

# one entry of TEAMS, e.g. teamlib-team_load_aware-3 (make codegen runs them beside the main
# library's compile, two jobs in all)
teamlib-%:
	@$(MAKE) --no-print-directory team-build KIND=$(firstword $(subst -, ,$*)) AGENTS=$(lastword $(subst -, ,$*))

# (what the runtime calls, with PY set to its own interpreter)
team-build:
	@echo "generating $(KIND) for $(AGENTS) agents ..."
	@$(PY) -m codegen --if-stale --agents $(AGENTS) --kind $(KIND) --out $(GEN)/team/$(KIND)-n$(AGENTS)
	@$(MAKE) --no-print-directory lib GEN=$(GEN)/team/$(KIND)-n$(AGENTS) OPT_COLD=$(OPT_TEAM_RECORDS)

# several runs of a main family in one loop (runtime/core/batch.py), built on first use
RUNS ?= 4
FAMILY ?= paper
batch-build:
	@echo "generating $(RUNS) runs of $(FAMILY) in one loop ..."
	@$(PY) -m codegen --if-stale --runs $(RUNS) --kind $(FAMILY) --out $(GEN)/batch/$(FAMILY)-r$(RUNS)
	@$(MAKE) --no-print-directory lib GEN=$(GEN)/batch/$(FAMILY)-r$(RUNS)

# the gradient of a run's cost for a main family (runtime/core/adjoint.py): make codegen
# builds every family's (python -m runtime.tune and its tests use them), the runtime any
# stale one on first use
ADJOINTS ?= paper swing swing_load_aware swing_geometric
adjointlib-%:
	@$(MAKE) --no-print-directory adjoint-build FAMILY=$*

adjoint-build:
	@echo "generating the gradient of $(FAMILY)'s runs ..."
	@$(PY) -m codegen --if-stale --adjoint --kind $(FAMILY) --out $(GEN)/adjoint/$(FAMILY)
	@$(MAKE) --no-print-directory lib GEN=$(GEN)/adjoint/$(FAMILY)

lib: check-cc $(GEN)/libacm.so

check-cc:
	@command -v $(CC) >/dev/null 2>&1 || { echo "error: C compiler '$(CC)' not found: install gcc (e.g. apt-get install gcc) or set CC=" >&2; exit 2; }

$(COLD): OPT = $(OPT_COLD)

$(FLAGS_STAMP): FORCE
	@mkdir -p $(BUILD)
	@echo '$(FLAGS_LINE)' | cmp -s - $@ || echo '$(FLAGS_LINE)' > $@

FORCE:

$(BUILD)/%.o: $(GEN)/%.c $(FLAGS_STAMP)
	@mkdir -p $(BUILD)
	@echo "compiling $(notdir $<) ($$(wc -c < $<) bytes; the records files take the longest, up to a minute each) ..."
	$(CC) $(CFLAGS) $(OPT) -c $< -o $@

# the longest compiles (the records, one file per plant) first, so that two jobs finish together
RECORDS = $(filter $(BUILD)/acm_records_%.o,$(OBJECTS))
$(GEN)/libacm.so: $(RECORDS) $(filter-out $(RECORDS),$(OBJECTS))
	$(CC) -shared -o $@ $(OBJECTS) -lm
	@echo "compiled $@ from $(words $(OBJECTS)) C files"

test: codegen
	$(PY) -m pytest -q -n 2 --dist worksteal

# the paper run needs the main library alone (make codegen builds the team libraries too;
# the runtime builds a team's on its first use)
main-lib: $(VENV)/.installed
	@echo "generating the C from symbolic/ (about 20 s; nothing to do when it is up to date) ..."
	$(PY) -m codegen --if-stale
	@$(MAKE) --no-print-directory -j2 lib

run:
	@test -f $(GEN)/libacm.so || echo "make run: about $(RUN_SECONDS) s on a fresh clone (install; compile the main library, no team or batch library; fly 60 s with figures); seconds once built"
	@$(MAKE) --no-print-directory main-lib
	$(PY) -m runtime.simulate --replay

# the run in $(RUN) as a video (the paper scenario's, run first if it is not there)
RUN ?= out/paper
animate: codegen
	@test -f $(RUN)/result.npz || $(PY) -m runtime.simulate --out $(RUN)
	$(PY) -m runtime.animate $(RUN)

bench: codegen
	$(PY) -m runtime.benchmark --campaign-runs 1000 --team-campaign-runs 1000

# the controllers side by side: out/compare/comparison.md and out/compare/figures/
compare: codegen
	$(PY) -m runtime.compare

# the same, regenerating the tracked docs/comparison.md and docs/figures/comparison.png
docs-compare: codegen
	$(PY) -m runtime.compare --out docs

# The controller packages (generated/package/, docs/deploying.md) in a C program that flies
# the plant of the zero-order-hold loop from libacm.so (runtime/deploy/c/sil_main.c), in double
# and in single precision: the paper's (sil, sil_float) and the load-aware one
# (sil_load_aware, sil_load_aware_float). The packages' own flags: strict C99, no FMA
# contraction (the same bits as the library's), nothing else.
PKG       := $(GEN)/package/paper
PKG_SRC   := $(PKG)/acm_paper.c $(PKG)/acm_paper_functions.c
PKG_LA    := $(GEN)/package/load_aware
PKG_LA_SRC := $(PKG_LA)/acm_load_aware.c $(PKG_LA)/acm_load_aware_functions.c
PKG_FLAGS := -std=c99 -Wall -Wextra -Werror -pedantic -O2 -ffp-contract=off
SIL_SRC   := runtime/deploy/c/sil_main.c
SIL_LINK  := -L$(GEN) -lacm -Wl,-rpath,$(abspath $(GEN)) -lm
# (libacm.so is linked at run time through the rpath, and not a prerequisite: the runtime
# checks it is current, and its own flags, e.g. make mutate's OPT=-O1, stay as built)
$(BUILD)/sil: $(SIL_SRC) $(PKG_SRC) $(PKG)/acm_paper.h
	$(CC) $(PKG_FLAGS) $(NATIVE) -I$(PKG) $(SIL_SRC) $(PKG_SRC) $(SIL_LINK) -o $@
$(BUILD)/sil_float: $(SIL_SRC) $(PKG_SRC) $(PKG)/acm_paper.h
	$(CC) $(PKG_FLAGS) $(NATIVE) -DACM_FLOAT -I$(PKG) $(SIL_SRC) $(PKG_SRC) $(SIL_LINK) -o $@
$(BUILD)/sil_load_aware: $(SIL_SRC) $(PKG_LA_SRC) $(PKG_LA)/acm_load_aware.h
	$(CC) $(PKG_FLAGS) $(NATIVE) -DSIL_LOAD_AWARE -I$(PKG_LA) $(SIL_SRC) $(PKG_LA_SRC) \
		$(SIL_LINK) -o $@
$(BUILD)/sil_load_aware_float: $(SIL_SRC) $(PKG_LA_SRC) $(PKG_LA)/acm_load_aware.h
	$(CC) $(PKG_FLAGS) $(NATIVE) -DSIL_LOAD_AWARE -DACM_FLOAT -I$(PKG_LA) $(SIL_SRC) \
		$(PKG_LA_SRC) $(SIL_LINK) -o $@
sil-build: $(BUILD)/sil $(BUILD)/sil_float $(BUILD)/sil_load_aware $(BUILD)/sil_load_aware_float

sil: codegen
	$(PY) -m runtime.sil
	$(PY) -m runtime.sil scenarios/load_aware/zoh_200hz_noise.toml --duration 20

# The package cross-compiled for a Cortex-M7 (runtime/deploy/mcu.py): sizes, worst stack, heap.
mcu: codegen mcu-toolchain
	$(PY) -m runtime.mcu

# The cross compiler, from the system packages. It says what it installs first, and installs
# only when asked: INSTALL=yes, or a yes at the prompt on a terminal.
MCU_PACKAGES := gcc-arm-none-eabi libnewlib-arm-none-eabi
mcu-toolchain:
	@command -v arm-none-eabi-gcc >/dev/null 2>&1 && exit 0; \
	echo "arm-none-eabi-gcc is missing: make mcu needs the Debian packages $(MCU_PACKAGES)"; \
	echo "(apt-get install, about 20 s)."; \
	if [ "$(INSTALL)" != yes ]; then \
		if [ -t 0 ]; then printf "install them now? [y/N] "; read answer; \
			case "$$answer" in y|Y|yes) ;; *) echo "not installed" >&2; exit 2;; esac; \
		else echo "error: not installed; run make mcu INSTALL=yes, or install them yourself" >&2; exit 2; fi; \
	fi; \
	echo "installing $(MCU_PACKAGES) ..."; \
	apt-get install -y -q $(MCU_PACKAGES) >/dev/null 2>&1 || \
	{ apt-get update -q >/dev/null 2>&1 && apt-get install -y -q $(MCU_PACKAGES) >/dev/null 2>&1; } || \
	{ echo "error: could not install them: apt-get install $(MCU_PACKAGES)" >&2; exit 2; }

# not part of `make test`: about 25 s per mutation (tests/mutations/ lists them)
mutate: $(VENV)/.installed
	$(PY) -m tests.mutate

lint: $(VENV)/.installed
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

clean:
	rm -rf $(BUILD) generated/libacm.so generated/team out
