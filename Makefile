# Two-command set-up on a machine with only Python 3 and pip:
#   make demo   create/refresh .venv, install, run the main job
#   make test   create/refresh .venv, install, run every test
# Every ROS 2 process started from here runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# and a per-run ROS_DOMAIN_ID, so no DDS packet leaves loopback.

PYTHON ?= python3
VENV ?= .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.constrained_mocap_ros.stamp
REQUIREMENTS := requirements.txt requirements-ros.txt requirements-test.txt requirements-lock.txt
PYTEST_ARGS ?=

# DDS isolation. Domain IDs 1..100 keep Fast DDS port numbers valid; one per make run
# (the PID of the shell evaluating this), unless the caller sets ROS_DOMAIN_ID.
ifndef ROS_DOMAIN_ID
ROS_DOMAIN_ID := $(shell echo $$(( $$$$ % 100 + 1 )))
endif
export ROS_DOMAIN_ID
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: venv test demo demo-real bench clean

venv: $(STAMP)

# Re-installs only when setup.py, setup.cfg, package.xml or a requirements file changed,
# or a file was added to/removed from nodes/ (a new node module is a new command).
$(STAMP): setup.py setup.cfg package.xml $(REQUIREMENTS) constrained_mocap_ros/nodes
	@test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip==26.3
	$(VPY) -m pip install --quiet -c requirements-lock.txt \
		-r requirements.txt -r requirements-ros.txt -r requirements-test.txt -e .
	@touch $@

# pytest exits 5 when it collected no test: that is not a failure of the suite.
test: venv
	@echo "ROS_DOMAIN_ID=$(ROS_DOMAIN_ID) ROS_AUTOMATIC_DISCOVERY_RANGE=$(ROS_AUTOMATIC_DISCOVERY_RANGE)"
	@rc=0; $(VPY) -m pytest test $(PYTEST_ARGS) || rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "pytest collected no tests"; rc=0; fi; exit $$rc

# The main job: the sample bags through bag_player -> tracker -> recorder (separate ROS 2
# processes), with and without constraints, then the report. DEMO_ARGS=--full for the long run.
DEMO_ARGS ?=
demo: venv
	$(VENV)/bin/constrained-mocap demo $(DEMO_ARGS)

# Real footage: Pose2Sim's public 4-camera recording (fetched from PyPI into out/demo_real/cache),
# calibration import, ingest, manual initial pose, tracking, report. DEMO_ARGS='--data DIR' skips the fetch.
demo-real: venv
	$(VENV)/bin/constrained-mocap demo --real $(DEMO_ARGS)

# The speed benchmarks with their JSON under out/bench/ (numbers, never test assertions).
bench: venv
	mkdir -p out/bench
	$(VENV)/bin/constrained-mocap bench solver --json out/bench/solver.json
	$(VENV)/bin/constrained-mocap bench tracker --cameras 7 --resolution 640x480 --compare workers=0 --json out/bench/tracker.json

# Removes build products only; .venv stays (delete it by hand to start over).
clean:
	rm -rf build install log *.egg-info .pytest_cache
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
