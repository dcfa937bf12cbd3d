# Builds several CMake build trees (Unix Makefiles) under one make jobserver, so that they share
# the -j slots: while one tree compiles its last long file, the other slot works on the next tree
# instead of idling. Called by scripts/test.sh:
#   make -j2 -f scripts/build_trees.mk TREES="build build-asan build-tsan"
TREES ?= build
.PHONY: all $(TREES)
all: $(TREES)
$(TREES):
	+$(MAKE) --no-print-directory -C $@
