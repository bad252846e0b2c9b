# apmdp: the verbs. `make demo` and `make test` work on a fresh machine of this kind.
PY ?= python3
PIP := $(PY) -m pip
PIP_INSTALL := $(PIP) install --disable-pip-version-check --no-build-isolation
# Extras the test suite needs, so that no test is skipped in CI.
TEST_EXTRAS ?= test,lang,train,viz,cluster,gym
# The demo: an English command planned on the default world (E1), drawn in demo-out/.
DEMO_COMMAND ?= go to the red room, then the second floor

.PHONY: install build test test-rust test-py stubtest browser lint fmt bench demo clean

install:  ## build the Rust core in release mode and install apmdp (editable) into $(PY)
	$(PIP) install --disable-pip-version-check "maturin>=1.9,<2"
	$(PIP_INSTALL) -e .

build:  ## rebuild the native module after a Rust change
	$(PIP_INSTALL) --no-deps -e .

test: browser ## install what the tests need, then run Rust tests, stub checks and pytest
	$(PIP) install --disable-pip-version-check "maturin>=1.9,<2"
	$(PIP_INSTALL) -e ".[$(TEST_EXTRAS)]"
	$(MAKE) test-rust stubtest test-py

browser:  ## Debian's chromium for the HTML test (apt-get as root or with sudo; no-op when present)
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; \
	  elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then SUDO=sudo; \
	  else echo "make: chromium is missing: run 'apt-get install chromium' as root" >&2; exit 1; fi; \
	  $$SUDO apt-get update -qq && \
	  $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium; }

test-rust:
	cargo test -p apmdp-core --release

stubtest:
	$(PY) -m mypy.stubtest apmdp._core --ignore-missing-stub

test-py:
	$(PY) -m pytest -q

lint:
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets --release -- -D warnings
	$(PY) -m ruff check python tests benches
	$(PY) -m ruff format --check python tests benches

fmt:
	cargo fmt --all
	$(PY) -m ruff format python tests benches
	$(PY) -m ruff check --fix python tests benches

bench:  ## end-to-end benchmarks (not part of make test)
	$(PY) benches/vi.py --json
	$(PY) benches/ltl.py --json --storm-pairs 20000

demo:  ## install (the language model on ONNX Runtime, no torch; pictures), then plan an English command and draw it
	$(PIP) install --disable-pip-version-check "maturin>=1.9,<2"
	$(PIP_INSTALL) -e ".[lang,viz]"
	mkdir -p demo-out
	$(PY) -m apmdp.cli plan "$(DEMO_COMMAND)" --world e1 \
	  --png demo-out/plan.png --html demo-out/plan.html

clean:
	cargo clean
	rm -rf python/apmdp/*.so .pytest_cache .hypothesis .ruff_cache .mypy_cache
