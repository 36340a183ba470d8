.PHONY: demo test bench test-fast fuzz
demo:
	bash bootstrap.sh demo
test:
	bash bootstrap.sh test
test-fast:
	bash bootstrap.sh test -m "not slow"
bench:
	bash bootstrap.sh bench
# Coverage-guided fuzzing of every reader (atheris), FUZZ_SECONDS per target. Each target's
# output is fuzz-findings/TARGET.log; a finding is fuzz-findings/TARGET/crash-* (or timeout-*):
# fix it in the reader and add the file to tests/fuzz_regressions/TARGET/.
FUZZ_SECONDS ?= 300
FUZZ_TARGETS ?= ros1 ros2_sqlite3 ros2_metadata mcap carmen cloud world commands config
FUZZ_PY ?= $(if $(wildcard .venv/bin/python),.venv/bin/python,python3)
fuzz:
	@mkdir -p fuzz-findings; status=0; for t in $(FUZZ_TARGETS); do \
	  PYTHONPATH=$(CURDIR) $(FUZZ_PY) -m tests.fuzz.run $$t --seconds $(FUZZ_SECONDS) \
	    --deep --artifacts fuzz-findings/$$t --work fuzz-findings/$$t.work \
	    > fuzz-findings/$$t.log 2>&1; rc=$$?; \
	  echo "fuzz $$t: exit $$rc, $$(grep -a -o 'executed_units: [0-9]*' fuzz-findings/$$t.log)"; \
	  [ $$rc = 0 ] || status=1; \
	done; exit $$status
