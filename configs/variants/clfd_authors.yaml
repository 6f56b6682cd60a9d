# clfd with the rules of the authors' own code where it differs from Algorithm 1 as written
# (docs/RESULTS.md, "Deviations"): every simulated step updates, one base candidate moved in place
# on mastery and then widened along the start line, fixed evaluation starts per candidate, q == w
# at the edge, N_d counting the base demo, disk radii drawn uniformly, the base demo from the start
# line's centre, the farthest-of-10 arc query. Any task: `python train.py --config
# configs/variants/clfd_authors.yaml --task push_v0`.
method:
  name: clfd
curriculum:
  update_on_eval: true
  base_candidate: in_place
  fixed_eval_starts: true
  score_at_w: edge
  budget_counts_base: true
  disk_draw: radius
  base_start: centre
  query_rule: farthest
