# Two commands: `make test` and `make demo`. Each creates .venv (python3.11) when missing and
# installs the package with its test extra, then runs. Discovery stays on this host.
PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: test demo bench install clean

$(STAMP): setup.py setup.cfg package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $@

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

demo: $(STAMP)
	$(VENV)/bin/bento bench
	$(VENV)/bin/bento demo
	$(VENV)/bin/bento session --task experiment1 --method autonomous --feedback --seeds 0-2

bench: $(STAMP)
	$(VENV)/bin/bento bench

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache .hypothesis
