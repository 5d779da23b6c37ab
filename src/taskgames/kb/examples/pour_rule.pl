% The pour rule of section III-C of the paper, as printed (load with --rules).
%
% True if some mix X is inside the Mug at the beginning of the timeline and a subset Y of it
% is inside the Pan at the end. partOf(X, Mix) enumerates the particles of the mix, so X is
% one particle and Y = X (a particle is the singleton set of itself); like the paper's, the
% rule does not say when the pour happened nor whether mix was spilled (and with Mug = Pan it
% also accepts mix that simply stayed in the mug).
occurs(pour(Mug, Pan)) :- hasType(Mix, liquid),
    partOf(X, Mix), subsetOf(Y, X),
    holds_tt(in(X, Mug), I1, TL),
    holds_tt(in(Y, Pan), I2, TL),
    begin(TL, Begin), end(TL, End),
    starts(I1, [Begin, End]),
    finishes(I2, [Begin, End]).
