% The three queries of the paper, with only the syntax repair Prolog needs (no space before an
% argument list; tilted-X(mug, pi/6) written tilted_x(mug, pi/6)). Each `?-` line is a query;
% taskgames.kb.PAPER_QUERIES reads them from this file.

% III-C: the pour rule (load pour_rule.pl with --rules first).
?- occurs(pour(Mug, Pan)).

% III-D: the poses of the mug while it was in contact with the hand.
?- holds_tt(contacts(mug, hand), I, TL), simulator_value_tt(position(mug, Ps), I, TL), simulator_value_tt(orientation(mug, Os), I, TL).

% IV-A: the mug's data while it was tilted by more than 30 degrees above the pancake maker.
?- holds_tt(tilted_x(mug, pi/6), I1, TL), holds_tt(above(mug, pancake_maker), I2, TL), cooccur(I1, I2), simulator_value_tt(data(mug, Data), I1, TL).
