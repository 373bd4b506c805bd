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
# The BlazePose keypoint detector's models (see the blazepose target).
BLAZEPOSE_DIR := $(VENV)/share/constrained_mocap_ros/models/blazepose
BLAZEPOSE_STAMP := $(BLAZEPOSE_DIR)/.installed
MEDIAPIPE_DOWNLOAD := $(VENV)/.mediapipe-wheel

# DDS isolation. Domain IDs 1..100 keep Fast DDS port numbers valid; one per make run
# (the PID of the shell evaluating this), unless the caller sets ROS_DOMAIN_ID.
ifndef ROS_DOMAIN_ID
ROS_DOMAIN_ID := $(shell echo $$(( $$$$ % 100 + 1 )))
endif
export ROS_DOMAIN_ID
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: venv blazepose test test-floor demo demo-real bench clean

venv: $(STAMP) $(BLAZEPOSE_STAMP)

# Re-installs only when setup.py, setup.cfg, package.xml or a requirements file changed,
# or a file was added to/removed from nodes/ (a new node module is a new command).
$(STAMP): setup.py setup.cfg package.xml $(REQUIREMENTS) constrained_mocap_ros/nodes
	@test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --upgrade pip==26.3
	$(VPY) -m pip install --quiet -c requirements-lock.txt \
		-r requirements.txt -r requirements-ros.txt -r requirements-test.txt -e .
	@touch $@

# The BlazePose 2D keypoint detector: ai-edge-litert (requirements-keypoints.txt) and the two
# model files (Apache-2.0) unpacked from the mediapipe 0.10.14 wheel, downloaded once here and
# never at run time. The wheel is fetched for a fixed platform: the models are the same in all.
blazepose: $(BLAZEPOSE_STAMP)

$(BLAZEPOSE_STAMP): $(STAMP) requirements-keypoints.txt
	$(VPY) -m pip install --quiet -c requirements-lock.txt -r requirements-keypoints.txt
	rm -rf $(MEDIAPIPE_DOWNLOAD)
	$(VPY) -m pip download --quiet --no-deps --only-binary=:all: --implementation cp \
		--python-version 3.11 --platform manylinux2014_x86_64 -d $(MEDIAPIPE_DOWNLOAD) mediapipe==0.10.14
	$(VENV)/bin/constrained-mocap keypoints install-models $(MEDIAPIPE_DOWNLOAD)/mediapipe-0.10.14-*.whl \
		--model-dir $(BLAZEPOSE_DIR)
	rm -rf $(MEDIAPIPE_DOWNLOAD)
	@touch $@

# pytest exits 5 when it collected no test: that is not a failure of the suite.
test: venv
	@echo "ROS_DOMAIN_ID=$(ROS_DOMAIN_ID) ROS_AUTOMATIC_DISCOVERY_RANGE=$(ROS_AUTOMATIC_DISCOVERY_RANGE)"
	@rc=0; $(VPY) -m pytest test $(PYTEST_ARGS) || rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "pytest collected no tests"; rc=0; fi; exit $$rc

# The same tests with the oldest versions setup.py allows (requirements-floor.txt: Ubuntu 24.04's
# numpy, SciPy, OpenCV, Matplotlib, PyYAML, tqdm, as rosdep installs them for ROS 2 Jazzy), in a
# second venv. CI runs it after `make test`.
FLOOR_VENV ?= .venv-floor
FLOOR_STAMP := $(FLOOR_VENV)/.constrained_mocap_ros.stamp
$(FLOOR_STAMP): setup.py setup.cfg package.xml $(REQUIREMENTS) requirements-floor.txt constrained_mocap_ros/nodes $(BLAZEPOSE_STAMP)
	@test -x $(FLOOR_VENV)/bin/python || $(PYTHON) -m venv $(FLOOR_VENV)
	$(FLOOR_VENV)/bin/python -m pip install --quiet --upgrade pip==26.3
	$(FLOOR_VENV)/bin/python -m pip install --quiet -c requirements-floor.txt -r requirements-floor.txt \
		-r requirements-ros.txt -r requirements-test.txt -r requirements-keypoints.txt -e .
	rm -rf $(FLOOR_VENV)/share/constrained_mocap_ros/models/blazepose
	mkdir -p $(FLOOR_VENV)/share/constrained_mocap_ros/models
	cp -r $(BLAZEPOSE_DIR) $(FLOOR_VENV)/share/constrained_mocap_ros/models/blazepose
	@touch $@

test-floor: $(FLOOR_STAMP)
	@echo "floor versions: $$($(FLOOR_VENV)/bin/python -c 'import numpy, scipy, cv2, matplotlib; print("numpy", numpy.__version__, "scipy", scipy.__version__, "opencv", cv2.__version__, "matplotlib", matplotlib.__version__)')"
	@rc=0; $(FLOOR_VENV)/bin/python -m pytest test $(PYTEST_ARGS) || rc=$$?; \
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
	$(VENV)/bin/constrained-mocap bench tracker --cameras 7 --resolution 640x480 --compare workers=-1 --json out/bench/tracker.json

# Removes build products only; .venv stays (delete it by hand to start over).
clean:
	rm -rf build install log *.egg-info .pytest_cache
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
