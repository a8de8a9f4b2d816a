# The suite's commands.  Each runs `make setup` first when the sources changed.
SHELL := /bin/bash
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
SOURCES := $(shell find backhoe_interfaces backhoe_ros backhoe_kinematics backhoe_dynamics backhoe_teleop backhoe_bag -type f -not -path '*/__pycache__/*' 2>/dev/null) tools/setup.sh tools/requirements.txt tools/requirements-py.txt tools/constraints.txt tools/lab-pc.txt
# One stamp per profile (tools/setup.sh): switching profiles sets the workspace up again.
export BACKHOE_PROFILE ?= default
STAMP := install/.backhoe-built-$(BACKHOE_PROFILE)

.PHONY: setup test demo bench soak dig study loop stability clean

setup: $(STAMP)

$(STAMP): $(SOURCES)
	bash tools/setup.sh
	touch $(STAMP)

# Two worker processes (pytest-xdist); a realtime test runs alone (test/conftest.py).
test: $(STAMP)
	source ./env.sh && python3 -m pytest test -q -p no:cacheprovider -n 2 --dist loadgroup

demo: $(STAMP)
	source ./env.sh && python3 tools/demo.py

bench: $(STAMP)
	source ./env.sh && python3 bench/run.py

# An hour of the closed loop, recorded, replayed and plotted (not in CI; MINUTES=60).
soak: $(STAMP)
	source ./env.sh && python3 bench/soak.py --minutes $(or $(MINUTES),60)

# The digging cycle three times in each named soil: soil moved, cycle times, terrain pictures
# (GRADE="HEIGHT SLOPE", m and rad: a design grade drawn in the cut's sections).
dig: $(STAMP)
	source ./env.sh && python3 bench/dig.py $(if $(GRADE),--grade $(GRADE))

# The simulated operators in every mode (levers iso and sae, position, rate, hybrid),
# without a link and at 100 ms round trip: cycle time, soil per hour, tip path, felt
# force, pump energy; to study_output/ (CYCLES=N per mode, default 2; GRADE="HEIGHT
# SLOPE" adds over- and under-dig).
study: $(STAMP)
	source ./env.sh && python3 bench/study.py $(if $(CYCLES),--cycles $(CYCLES)) $(if $(GRADE),--grade $(GRADE))

# The closed loop's goals in lockstep, with and without the five-process demo's timing
# (not in CI).
loop: $(STAMP)
	source ./env.sh && python3 bench/loop.py

# A step of the intent at every hand and link round trip, in lockstep and across
# processes: does the stylus settle (not in CI).
stability: $(STAMP)
	source ./env.sh && python3 bench/stability.py

clean:
	rm -rf build install log
