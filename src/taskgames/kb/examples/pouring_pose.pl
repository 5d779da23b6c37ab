% Example rule file (taskgames query ... --rules src/taskgames/kb/examples/pouring_pose.pl).
%
% A new fluent: the container is tilted by more than 30 degrees while above the pancake maker
% (the paper's IV-A selection as one interval), and an event for a long spill.
pouring_pose(O, I, TL) :-
    holds_tt(tilted(O, pi/6), I1, TL),
    holds_tt(above(O, pancake_maker), I2, TL),
    interval_intersection(I1, I2, I).

holds_tt(pouring(O), I, TL) :- pouring_pose(O, I, TL).

occurs(long_spill(C, TL)) :- occurs(spill(C, table), [B, E], TL), E - B > 0.5.
