# Set-up and everyday targets. `make demo` and `make test` work on a fresh clone.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
WTKIT := $(VENV)/bin/wtkit
STAMP := $(VENV)/.installed
DEMO ?= runs/demo
DEMO_WEIGHTS ?= weights/wtkit-yolov5s-turbine.pt
WTA_WEIGHTS ?= weights/wtkit-yolov5s-turbine-wta.pt

.PHONY: venv install demo test lint bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q -e ".[dev]"
	touch $(STAMP)

install: $(STAMP)

# The whole pipeline on a small built-in default: data -> detect -> fine-tune -> mAP -> real photos -> DQN -> policy tables
# (a short DQN run with the shipped detector in the loop, yolo perception, then the oracle ablation).
demo: $(STAMP)
	$(WTKIT) gen-data --out $(DEMO)/data --num-images 48 --seed 0 --workers 2 --resolution 320x240 --overwrite \
		--config data/scene-exposure.yaml
	$(WTKIT) detect $(DEMO)/data/images/val --weights $(DEMO_WEIGHTS) --imgsz 320 --out $(DEMO)/detect --save-txt --save-json
	$(WTKIT) train-detector --data $(DEMO)/data/data.yaml --weights $(DEMO_WEIGHTS) --epochs 2 --imgsz 320 --batch 8 \
		--workers 0 --project $(DEMO) --name detector --exist-ok
	$(WTKIT) eval --map --data $(DEMO)/data/data.yaml --split val --weights $(DEMO)/detector/weights/best.pt --imgsz 320 \
		--batch 8 --json-out $(DEMO)/eval/metrics.json --plots $(DEMO)/eval/plots --save-predictions $(DEMO)/eval/predictions.json
	$(WTKIT) import-masks --images data/real-demo/images --masks data/real-demo/masks --out $(DEMO)/real --overwrite
	$(WTKIT) eval --map --data $(DEMO)/real/data.yaml --split val --weights $(DEMO_WEIGHTS) --imgsz 640 --batch 4 \
		--json-out $(DEMO)/real/metrics.json --error-figures $(DEMO)/real/errors
	$(WTKIT) eval --map --data $(DEMO)/real/data.yaml --split val --weights $(WTA_WEIGHTS) --imgsz 640 --batch 4 \
		--json-out $(DEMO)/real/metrics_wta.json
	$(WTKIT) train-policy --steps 600 --weights $(DEMO_WEIGHTS) --project $(DEMO) --name policy --seed 0
	$(WTKIT) eval --policy $(DEMO)/policy/model.zip --episodes 5 --json-out $(DEMO)/policy/eval.json --plots $(DEMO)/policy/eval
	$(WTKIT) eval --policy $(DEMO)/policy/model.zip --perception oracle --episodes 10 \
		--json-out $(DEMO)/policy/eval_oracle.json
	$(WTKIT) eval --policy weights/wtkit-dqn-turbine.zip --episodes 8 --json-out $(DEMO)/shipped-policy/eval.json \
		--video $(DEMO)/shipped-policy/videos --video-episodes 1
	@echo ""
	@echo "demo results in $(DEMO)/:"
	@echo "  data/preview.jpg        labelled synthetic images of the shipped detector's last training scenes (power lines,"
	@echo "                          blade close-ups, ground detail, auto exposure: data/scene-exposure.yaml; data/data.yaml)"
	@echo "  detect/                 shipped detector's boxes on the val images"
	@echo "  detector/               2-epoch fine-tune (weights, results.csv, plots)"
	@echo "  eval/                   mAP report (metrics.json) and plots"
	@echo "  real/                   4 real UAV photographs (data/real-demo, WTA, Apache-2.0) as a dataset with per-turbine"
	@echo "                          boxes, the shipped detector's mAP on them and its worst errors (errors/), and the"
	@echo "                          real-tuned detector's (metrics_wta.json; it was trained on these photographs)"
	@echo "  policy/                 600-step DQN run with the shipped detector in the loop (model.zip, plots),"
	@echo "                          its evaluation table (eval.json) and the oracle ablation (eval_oracle.json)"
	@echo "  shipped-policy/         the shipped DQN (weights/wtkit-dqn-turbine.zip) on 8 episodes, and a video"
	@echo "                          of one: camera with the tracked box and leading edge, top view of the path"

test: $(STAMP)
	$(PY) -m pytest -q tests

lint: $(STAMP)
	$(VENV)/bin/ruff check wtkit tests benchmarks

bench: $(STAMP)
	$(PY) benchmarks/bench_gen.py
	$(PY) benchmarks/bench_detect.py
	$(PY) benchmarks/bench_eval.py
	$(PY) benchmarks/bench_train.py
	$(PY) benchmarks/bench_env.py
	$(PY) benchmarks/bench_pylons.py
	$(PY) benchmarks/bench_exposure.py

clean:
	rm -rf runs $(VENV) .pytest_cache
