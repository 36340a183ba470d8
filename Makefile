.PHONY: demo test bench test-fast
demo:
	bash bootstrap.sh demo
test:
	bash bootstrap.sh test
test-fast:
	bash bootstrap.sh test -m "not slow"
bench:
	bash bootstrap.sh bench
