"""Time n iterations of the recipe fine-tuning (ReLeaSE), no evaluation."""
import sys, time, torch
torch.set_num_threads(1)
from sreinforce.chem import weights
from sreinforce.chem.config import ReleaseConfig
from sreinforce.chem.reward import logp_reward
from sreinforce.chem.train import finetune
n = int(sys.argv[1]) if len(sys.argv) > 1 else 3
algo = sys.argv[2] if len(sys.argv) > 2 else "release"
cfg = ReleaseConfig(algo=algo, seed=0, n_iterations=n, baseline="mean", max_tries=1, gamma=1.0,
                    kl_coef=0.6, repeat_limit=2, lr=2e-3, anneal_lr=True, grammar_mask=True,
                    anchor_coef=0.5, n_policy_replay=100, reward_out=0.0, n_to_generate=200)
model, _ = weights.generator(None)
pred, _ = weights.predictor(cfg.predictor)
rf = logp_reward(pred.predict, cfg)
t = time.time()
res = finetune(model, rf, cfg, log=lambda s: None)
print("ft", round(time.time() - t, 2), [round(r["seconds"], 2) for r in res["rows"]],
      "reward", res["rows"][-1]["policy_reward"])
import hashlib
h = hashlib.sha256()
for p in model.parameters():
    h.update(p.detach().numpy().tobytes())
print("params", h.hexdigest()[:16])
