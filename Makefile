# Two commands do all the set-up: `make demo` (one sim episode) and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test lint venv sysdeps clean train finetune-data finetune finetune-all ship-all \
	finetune-context ship-context finetune-lookalike ship-lookalike size-prior ablations eval \
	instance-classes

$(STAMP): pyproject.toml
	@$(MAKE) --no-print-directory sysdeps
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first and pinned: the CPU wheel on local disk, never a multi-GB CUDA build
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[test,da3,ray,rerun,realsense]"
	# DA3's network code only: its declared dependencies (open3d, xformers, CUDA torchvision) are not needed
	$(BIN)/pip install -q --no-deps depth-anything-3
	touch $(STAMP)

venv: $(STAMP)

# System packages: Mesa's libEGL (headless MuJoCo rendering) and libusb (librealsense), required;
# the WordNet database (the perception lexicon, perception/language), else a warning. Installed when missing
# (as root), else it says what to install.
WORDNET_DB := /usr/share/wordnet/index.noun
sysdeps:
	@req=""; wn=""; \
	ldconfig -p | grep -q 'libEGL.so.1' || req="libegl1 libgl1 libgles2 libegl-mesa0"; \
	ldconfig -p | grep -q 'libusb-1.0.so.0' || req="$$req libusb-1.0-0"; \
	[ -f $(WORDNET_DB) ] || [ -f "$${WNSEARCHDIR:-/nonexistent}/index.noun" ] || wn="wordnet-base"; \
	if [ -n "$$req$$wn" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq; \
	    [ -z "$$req" ] || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$req || exit 1; \
	    [ -z "$$wn" ] || DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$wn || exit 1; \
	  elif [ -n "$$req" ]; then \
	    echo "needed: sudo apt-get install $$req $$wn"; exit 1; \
	  else \
	    echo "warning: no WordNet database: unseen words reach the backbone unchanged" \
	      "(sudo apt-get install wordnet-base, or set WNSEARCHDIR)"; \
	  fi; \
	fi

demo: sysdeps $(STAMP)
	$(BIN)/triangulang episode --out out/demo

test: sysdeps $(STAMP)
	$(BIN)/python -m pytest -q

# The embedded perception model (issue 5): data, then every training stage (resumable).
train: $(STAMP)
	$(BIN)/triangulang datagen --scenes 2400 --views 8 --seed 0 --out data/train --workers 2
	$(BIN)/triangulang datagen --scenes 300 --views 8 --seed 1000000 --out data/val --workers 2
	$(BIN)/triangulang train --config perception/training/configs/sim.yaml --resume

# The shipped backbone trained further (after `make train`): wrist viewpoints and shifted worlds
# (seeds 30M-32M and 1.1M, apart from every benchmark's). The shifted axes: not `shapes` (its
# novel classes stay held out), not `camera` (other image sizes) nor `calibration` (wrong
# poses, true images). Both recipes measured below the shipped backbone (the training README).
FT_SHIFT := clutter appearance lighting noise
finetune-data: $(STAMP)
	$(BIN)/triangulang datagen --scenes 1200 --views 8 --seed 30000000 --viewpoints wrist \
	  --out data/wrist --workers 2
	$(BIN)/triangulang datagen --scenes 1200 --views 8 --seed 31000000 \
	  --shift $(FT_SHIFT) --out data/shift --workers 2
	$(BIN)/triangulang datagen --scenes 1200 --views 8 --seed 32000000 --viewpoints wrist \
	  --shift $(FT_SHIFT) --out data/shift_wrist --workers 2
	$(BIN)/triangulang datagen --scenes 200 --views 8 --seed 1100000 --viewpoints wrist \
	  --shift $(FT_SHIFT) --out data/val_shift_wrist --workers 2

finetune: finetune-data
	for r in finetune_shift finetune_wrist; do $(BIN)/triangulang train --resume --no-progress \
	  --config perception/training/configs/$$r.yaml --stage finetune --stage calibrate; done

# The backbone trained on every class the shifted worlds name (the shapes axis's novel classes
# as trained classes, `classes: all` in the recipe), after `make finetune-data`: two more
# folders of shifted worlds with them (seeds 33M, 34M) and their validation folder (1.2M).
FT_ALL := clutter shapes appearance lighting noise
finetune-all: finetune-data
	$(BIN)/triangulang datagen --scenes 1200 --views 8 --seed 33000000 --shift $(FT_ALL) \
	  --out data/shift_shapes --workers 2
	$(BIN)/triangulang datagen --scenes 200 --views 8 --seed 1200000 --shift $(FT_ALL) \
	  --out data/val_shift_shapes --workers 2
	$(BIN)/triangulang datagen --scenes 600 --views 8 --seed 34000000 --viewpoints wrist \
	  --shift $(FT_ALL) --out data/shift_shapes_wrist --workers 2
	$(BIN)/triangulang train --resume --no-progress --config \
	  perception/training/configs/finetune_all.yaml --stage finetune --stage calibrate

# The shipped checkpoints since 2026-12-24: `make train` (the eight-class backbone and the
# decoder on its features), `make finetune-all`, then this. The backbone make train shipped
# stays the decoder's (gasa_backbone.pt, float16); finetune_all's becomes the default.
ship-all:
	$(BIN)/python benchmarks/stage_backbone.py runs/finetune_all/finetune \
	  perception/checkpoints --pair-decoder
	cp runs/finetune_all/finetune/metrics.json perception/checkpoints/finetune_metrics.json

# Recipes that train the shipped backbone further and ship it in float16: `context` (grown by a
# stride-16 context stage, after `make finetune-all`), `lookalike` (lookalike absent phrases,
# after `make finetune-context`); perception/training/README.md.
FT_RECIPES := context lookalike
$(addprefix finetune-,$(FT_RECIPES)): finetune-%: $(STAMP)
	$(BIN)/triangulang train --resume --no-progress --config \
	  perception/training/configs/finetune_$*.yaml --stage finetune --stage calibrate

$(addprefix ship-,$(FT_RECIPES)): ship-%:
	$(BIN)/python benchmarks/stage_backbone.py runs/finetune_$*/finetune \
	  perception/checkpoints --float16
	cp runs/finetune_$*/finetune/metrics.json perception/checkpoints/finetune_metrics.json

# The class competition's instance classifier (perception/backbones/instance_classes.py), on
# the training folders of `make train`, `make finetune-data` and `make finetune-all` (resumable:
# rerun to continue); ~20 min on 2 cores.
IC_TRAIN := data/train data/shift data/shift_shapes data/wrist data/shift_shapes_wrist
instance-classes: $(STAMP)
	$(BIN)/python -m perception.training.instance_classes --out runs/instance_classes \
	  --train $(IC_TRAIN) --val data/val data/val_shift_shapes data/val_shift_wrist
	cp runs/instance_classes/classifier.pt perception/checkpoints/instance_classes.pt

# The class competition's size prior (perception/size_prior.py), fitted through the shipped
# backbone on training-range scenes (seeds 72,100+) and written into its checkpoint; rerun
# after shipping a backbone (the staging writes a checkpoint without one). ~15 min.
size-prior: $(STAMP)
	$(BIN)/python benchmarks/fit_size_prior.py --worlds all none --scenes 160 80 --write

# Decoder ablations at an equal 1,000-step budget on the sim run's backbone and cache (after
# `make train`): NAME (default decoder seed 1) and NAME_s2 / NAME_s3 (training seeds 2, 3).
ABL := full: no_gasa:kernel=none no_pe:world_pe=false neither:kernel=none,world_pe=false \
       rbf:kernel=rbf cross_view:mode=cross_view
ablations: $(STAMP)
	for a in $(ABL); do n=$${a%%:*}; sets=$$(echo $${a#*:} | tr , ' '); \
	  for s in 1 2 3; do out=runs/abl/$$n; [ $$s = 1 ] || out=$${out}_s$$s; \
	    [ -f $$out/decoder/gasa_decoder.pt ] && continue; \
	    $(BIN)/triangulang train --config perception/training/configs/ablation.yaml \
	      --stage decoder --stage calibrate --no-progress --out $$out \
	      $$(for kv in $$sets; do echo --decoder-set $$kv; done) --decoder-train-set seed=$$s; \
	  done; done

# The issue-5 tables, both phrasings, every trained ablation side by side (runs/eval_*/).
eval: $(STAMP)
	for p in train val; do $(BIN)/triangulang eval-perception --split val --phrasing $$p \
	  --out runs/eval_$$p --scenes 100 --seeds 0 1 2 --posefree-scenes 30 \
	  $$(for d in runs/abl/*/decoder/gasa_decoder.pt; do n=$${d#runs/abl/}; \
	     echo --ablation abl_$${n%%/*}=$$d; done); \
	  $(BIN)/python benchmarks/ablation_seeds.py runs/eval_$$p/metrics.json; done

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) out .pytest_cache
