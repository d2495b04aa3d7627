# alpha-2 (the paper's §III-D): a role detector (GRU, 64 hidden, reading the human's actions) picks, step by
# step, which of two role policies acts; the role policies are cogail_alpha1 unless the recipe is told
# otherwise. Built by the whole recipe, not by the GAIL trainer alone:
#   cogail train policy=cogail_role_switch env=fetch_quest budget=small output_dir=DIR [key=value ...]
#   cogail role-detector recipe env=fetch_quest budget=small output_dir=DIR policy=cogail   # cogail role policies
# switch_rule: what the robot does before the detector is sure ("follow" the most likely role at every step,
# or "commit" to the first role whose probability reaches `confidence`, acting in the most likely one until
# then); see CogailRoleSwitchConfig for what was measured.
type: cogail_role_switch
switch_rule: follow
confidence: 0.9
