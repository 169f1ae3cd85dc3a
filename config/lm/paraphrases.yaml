description: Prompts worded unlike the training captions, each labelled with the canonical caption it
  means (scripts/make_paraphrases.py)
items:
- prompt: Using just the left, extend your hand toward the ball, next slide it over with your left one.
  canonical: Approach the ball with left hand, then move it with left hand.
  object: ball
  verbs:
  - approach
  - move
  hands:
  - left
  - left
- prompt: Slowly, reach for the ball left-handed and after that turn it left-handed.
  canonical: Approach the ball with left hand, then rotate it with left hand.
  object: ball
  verbs:
  - approach
  - rotate
  hands:
  - left
  - left
- prompt: I'd like you to get a firm hold on the ball using both palms and after that two-handed, twist
    it.
  canonical: Grasp the ball with both hands, then rotate it with both hands.
  object: ball
  verbs:
  - grasp
  - rotate
  hands:
  - both
  - both
- prompt: Hey robot, hoist the ball using both palms.
  canonical: Lift the ball with both hands.
  object: ball
  verbs:
  - lift
  hands:
  - both
- prompt: Now using both palms, drag the ball across the table and later twist it with your right one.
  canonical: Move the ball with both hands, then rotate it with right hand.
  object: ball
  verbs:
  - move
  - rotate
  hands:
  - both
  - right
- prompt: Hey robot, carry the ball somewhere else with the left palm.
  canonical: Move the ball with left hand.
  object: ball
  verbs:
  - move
  hands:
  - left
- prompt: Go ahead and using your right, carry the ball somewhere else and after that with the left palm,
    lay it down.
  canonical: Move the ball with right hand, then place it with left hand.
  object: ball
  verbs:
  - move
  - place
  hands:
  - right
  - left
- prompt: A few times, with the left palm, put the ball back on the table, next lower it onto the table
    using just the right.
  canonical: Place the ball with left hand, then place it with right hand.
  object: ball
  verbs:
  - place
  - place
  hands:
  - left
  - right
- prompt: Take hold of the banana using your right.
  canonical: Grasp the banana with right hand.
  object: banana
  verbs:
  - grasp
  hands:
  - right
- prompt: Now give the banana away using just the left.
  canonical: Hand over the banana with left hand.
  object: banana
  verbs:
  - hand over
  hands:
  - left
- prompt: Can you bring the banana up off the table using just the left for me?
  canonical: Lift the banana with left hand.
  object: banana
  verbs:
  - lift
  hands:
  - left
- prompt: Can you left-handed, bring the banana up off the table, followed by with the left palm, put
    it back on the table for me?
  canonical: Lift the banana with left hand, then place it with left hand.
  object: banana
  verbs:
  - lift
  - place
  hands:
  - left
  - left
- prompt: Go ahead and raise the banana using your right.
  canonical: Lift the banana with right hand.
  object: banana
  verbs:
  - lift
  hands:
  - right
- prompt: Hey robot, with the right palm, slide the banana over and later get a firm hold on it with the
    left palm.
  canonical: Move the banana with right hand, then grasp it with left hand.
  object: banana
  verbs:
  - move
  - grasp
  hands:
  - right
  - left
- prompt: Could you lower the banana onto the table with the right palm and later extend your hand toward
    it using just the left?
  canonical: Place the banana with right hand, then approach it with left hand.
  object: banana
  verbs:
  - place
  - approach
  hands:
  - right
  - left
- prompt: Twist the banana using your right and later present it right-handed, slowly.
  canonical: Rotate the banana with right hand, then hand it over with right hand.
  object: banana
  verbs:
  - rotate
  - hand over
  hands:
  - right
  - right
- prompt: Can you turn the banana around right-handed, next pick it up using your right for me?
  canonical: Rotate the banana with right hand, then lift it with right hand.
  object: banana
  verbs:
  - rotate
  - lift
  hands:
  - right
  - right
- prompt: Go ahead and twist the banana using just the right and after that using just the left, rest
    it on the table.
  canonical: Rotate the banana with right hand, then place it with left hand.
  object: banana
  verbs:
  - rotate
  - place
  hands:
  - right
  - left
- prompt: Hey robot, offer the bottle to someone with the left palm and later right-handed, lay it down.
  canonical: Hand over the bottle with left hand, then place it with right hand.
  object: bottle
  verbs:
  - hand over
  - place
  hands:
  - left
  - right
- prompt: Go ahead and offer the bottle to someone using your right and after that get a firm hold on
    it right-handed.
  canonical: Hand over the bottle with right hand, then grasp it with right hand.
  object: bottle
  verbs:
  - hand over
  - grasp
  hands:
  - right
  - right
- prompt: Now left-handed, bring the bottle up off the table, next wiggle it back and forth with your
    left one.
  canonical: Lift the bottle with left hand, then shake it with left hand.
  object: bottle
  verbs:
  - lift
  - shake
  hands:
  - left
  - left
- prompt: Go ahead and relocate the bottle using just the left and after that with your right one, grip
    it.
  canonical: Move the bottle with left hand, then grasp it with right hand.
  object: bottle
  verbs:
  - move
  - grasp
  hands:
  - left
  - right
- prompt: Go ahead and with your right one, slide the bottle over.
  canonical: Move the bottle with right hand.
  object: bottle
  verbs:
  - move
  hands:
  - right
- prompt: Can you lower the bottle onto the table with the right palm, next using your right, get a firm
    hold on it for me?
  canonical: Place the bottle with right hand, then grasp it with right hand.
  object: bottle
  verbs:
  - place
  - grasp
  hands:
  - right
  - right
- prompt: Turn the bottle around using your right and afterwards grip it with the left palm, quickly.
  canonical: Rotate the bottle with right hand, then grasp it with left hand.
  object: bottle
  verbs:
  - rotate
  - grasp
  hands:
  - right
  - left
- prompt: Turn the bottle using just the right, followed by using just the right, hoist it, gently.
  canonical: Rotate the bottle with right hand, then lift it with right hand.
  object: bottle
  verbs:
  - rotate
  - lift
  hands:
  - right
  - right
- prompt: Slowly, grip the box left-handed, followed by with the left palm, raise it.
  canonical: Grasp the box with left hand, then lift it with left hand.
  object: box
  verbs:
  - grasp
  - lift
  hands:
  - left
  - left
- prompt: Now take hold of the box with the right palm and after that carry it somewhere else with the
    right palm.
  canonical: Grasp the box with right hand, then move it with right hand.
  object: box
  verbs:
  - grasp
  - move
  hands:
  - right
  - right
- prompt: Using your right, grip the box and afterwards rest it on the table with your right one.
  canonical: Grasp the box with right hand, then place it with right hand.
  object: box
  verbs:
  - grasp
  - place
  hands:
  - right
  - right
- prompt: 'Your job: give the box away using both palms and afterwards grab it using both palms.'
  canonical: Hand over the box with both hands, then grasp it with both hands.
  object: box
  verbs:
  - hand over
  - grasp
  hands:
  - both
  - both
- prompt: Could you present the box right-handed and later using just the left, swivel it?
  canonical: Hand over the box with right hand, then rotate it with left hand.
  object: box
  verbs:
  - hand over
  - rotate
  hands:
  - right
  - left
- prompt: Go ahead and pick the box up using your left, next jostle it left-handed.
  canonical: Lift the box with left hand, then shake it with left hand.
  object: box
  verbs:
  - lift
  - shake
  hands:
  - left
  - left
- prompt: With the right palm, turn the box around, next turn it with the left palm.
  canonical: Rotate the box with right hand, then rotate it with left hand.
  object: box
  verbs:
  - rotate
  - rotate
  hands:
  - right
  - left
- prompt: I'd like you to go for the box using both palms and after that rest it on the table with both
    of your hands.
  canonical: Approach the box with both hands, then place it with both hands.
  object: box_lid
  verbs:
  - approach
  - place
  hands:
  - both
  - both
- prompt: Go ahead and go for the box using just the left, followed by using your left, give it away.
  canonical: Approach the box with left hand, then hand it over with left hand.
  object: box_lid
  verbs:
  - approach
  - hand over
  hands:
  - left
  - left
- prompt: Go ahead and with your left one, crack the box ajar and later with the right palm, extend your
    hand toward it.
  canonical: Open the box with left hand, then approach it with right hand.
  object: box_lid
  verbs:
  - open
  - approach
  hands:
  - left
  - right
- prompt: 'Your job: raise the lid of the box with the left palm and after that with the left palm, swing
    the lid of it down.'
  canonical: Open the box with left hand, then close it with left hand.
  object: box_lid
  verbs:
  - open
  - close
  hands:
  - left
  - left
- prompt: Can you raise the lid of the box using your right and afterwards with your right one, take hold
    of it for me?
  canonical: Open the box with right hand, then grasp it with right hand.
  object: box_lid
  verbs:
  - open
  - grasp
  hands:
  - right
  - right
- prompt: Now reach for the can with both of your hands and afterwards set it down with your two hands.
  canonical: Approach the can with both hands, then place it with both hands.
  object: can
  verbs:
  - approach
  - place
  hands:
  - both
  - both
- prompt: Could you extend your hand toward the can left-handed, next using your left, hold it out for
    someone?
  canonical: Approach the can with left hand, then hand it over with left hand.
  object: can
  verbs:
  - approach
  - hand over
  hands:
  - left
  - left
- prompt: With the right palm, reach toward the can, followed by spin it using just the right.
  canonical: Approach the can with right hand, then rotate it with right hand.
  object: can
  verbs:
  - approach
  - rotate
  hands:
  - right
  - right
- prompt: Hey robot, get a firm hold on the can using your right, followed by slide it over with your
    right one.
  canonical: Grasp the can with right hand, then move it with right hand.
  object: can
  verbs:
  - grasp
  - move
  hands:
  - right
  - right
- prompt: Using your left, give the can away and afterwards with both of your hands, seize it.
  canonical: Hand over the can with left hand, then grasp it with both hands.
  object: can
  verbs:
  - hand over
  - grasp
  hands:
  - left
  - both
- prompt: I'd like you to pick the can up using your left and after that left-handed, look it over.
  canonical: Lift the can with left hand, then inspect it with left hand.
  object: can
  verbs:
  - lift
  - inspect
  hands:
  - left
  - left
- prompt: I'd like you to using your right, bring the can up off the table, next using just the right,
    spin it.
  canonical: Lift the can with right hand, then rotate it with right hand.
  object: can
  verbs:
  - lift
  - rotate
  hands:
  - right
  - right
- prompt: Now put the can back on the table with your two hands and afterwards reach for it with your
    right one.
  canonical: Place the can with both hands, then approach it with right hand.
  object: can
  verbs:
  - place
  - approach
  hands:
  - both
  - right
- prompt: Go ahead and using your left, set the can down and afterwards present it with your right one.
  canonical: Place the can with left hand, then hand it over with right hand.
  object: can
  verbs:
  - place
  - hand over
  hands:
  - left
  - right
- prompt: Can you put the can back on the table right-handed, followed by using both palms, grip it for
    me?
  canonical: Place the can with right hand, then grasp it with both hands.
  object: can
  verbs:
  - place
  - grasp
  hands:
  - right
  - both
- prompt: Could you right-handed, lower the can onto the table and after that raise it using just the
    right?
  canonical: Place the can with right hand, then lift it with right hand.
  object: can
  verbs:
  - place
  - lift
  hands:
  - right
  - right
- prompt: Hey robot, using a pair of hands, reach for the cup.
  canonical: Approach the cup with both hands.
  object: cup
  verbs:
  - approach
  hands:
  - both
- prompt: Reach for the cup with your two hands, followed by drag it across the table with your two hands,
    please.
  canonical: Approach the cup with both hands, then move it with both hands.
  object: cup
  verbs:
  - approach
  - move
  hands:
  - both
  - both
- prompt: Quickly, seize the cup two-handed.
  canonical: Grasp the cup with both hands.
  object: cup
  verbs:
  - grasp
  hands:
  - both
- prompt: 'Your job: get a firm hold on the cup two-handed and afterwards using a pair of hands, give
    it away.'
  canonical: Grasp the cup with both hands, then hand it over with both hands.
  object: cup
  verbs:
  - grasp
  - hand over
  hands:
  - both
  - both
- prompt: 'Your job: using just the left, get a firm hold on the cup.'
  canonical: Grasp the cup with left hand.
  object: cup
  verbs:
  - grasp
  hands:
  - left
- prompt: With the left palm, get a firm hold on the cup and after that rest it on the table left-handed.
  canonical: Grasp the cup with left hand, then place it with left hand.
  object: cup
  verbs:
  - grasp
  - place
  hands:
  - left
  - left
- prompt: Hey robot, using your right, give the cup away and later give it away with your left one.
  canonical: Hand over the cup with right hand, then hand it over with left hand.
  object: cup
  verbs:
  - hand over
  - hand over
  hands:
  - right
  - left
- prompt: Can you offer the cup to someone right-handed and later carry it somewhere else using your right
    for me?
  canonical: Hand over the cup with right hand, then move it with right hand.
  object: cup
  verbs:
  - hand over
  - move
  hands:
  - right
  - right
- prompt: Hey robot, with both of your hands, raise the cup and later with your two hands, twist it.
  canonical: Lift the cup with both hands, then rotate it with both hands.
  object: cup
  verbs:
  - lift
  - rotate
  hands:
  - both
  - both
- prompt: Can you right-handed, pick the cup up for me?
  canonical: Lift the cup with right hand.
  object: cup
  verbs:
  - lift
  hands:
  - right
- prompt: Carefully, with the left palm, lower the cup onto the table.
  canonical: Place the cup with left hand.
  object: cup
  verbs:
  - place
  hands:
  - left
- prompt: 'Your job: using your left, put the cup back on the table and afterwards using your left, go
    for it.'
  canonical: Place the cup with left hand, then approach it with left hand.
  object: cup
  verbs:
  - place
  - approach
  hands:
  - left
  - left
- prompt: Swivel the cup using just the left, followed by with your left one, carry it somewhere else,
    please.
  canonical: Rotate the cup with left hand, then move it with left hand.
  object: cup
  verbs:
  - rotate
  - move
  hands:
  - left
  - left
- prompt: Seize the hammer using just the left.
  canonical: Grasp the hammer with left hand.
  object: hammer
  verbs:
  - grasp
  hands:
  - left
- prompt: Pick the hammer up using your left, followed by using just the left, turn it.
  canonical: Lift the hammer with left hand, then rotate it with left hand.
  object: hammer
  verbs:
  - lift
  - rotate
  hands:
  - left
  - left
- prompt: Now relocate the hammer using your left and after that reach toward it right-handed.
  canonical: Move the hammer with left hand, then approach it with right hand.
  object: hammer
  verbs:
  - move
  - approach
  hands:
  - left
  - right
- prompt: Can you with the right palm, slide the hammer over, next reach toward it using just the right
    for me?
  canonical: Move the hammer with right hand, then approach it with right hand.
  object: hammer
  verbs:
  - move
  - approach
  hands:
  - right
  - right
- prompt: Go ahead and with your right one, slide the hammer over, next using just the right, slide it
    over.
  canonical: Move the hammer with right hand, then move it with right hand.
  object: hammer
  verbs:
  - move
  - move
  hands:
  - right
  - right
- prompt: Can you carry the hammer somewhere else using your right, next twist it using your left for
    me?
  canonical: Move the hammer with right hand, then rotate it with left hand.
  object: hammer
  verbs:
  - move
  - rotate
  hands:
  - right
  - left
- prompt: Carefully, set the hammer down with the left palm and later left-handed, reach for it.
  canonical: Place the hammer with left hand, then approach it with left hand.
  object: hammer
  verbs:
  - place
  - approach
  hands:
  - left
  - left
- prompt: 'Your job: lower the hammer onto the table using your left, next rest it on the table with the
    left palm.'
  canonical: Place the hammer with left hand, then place it with left hand.
  object: hammer
  verbs:
  - place
  - place
  hands:
  - left
  - left
- prompt: Go ahead and lower the hammer onto the table using just the right, next with your left one,
    grip it.
  canonical: Place the hammer with right hand, then grasp it with left hand.
  object: hammer
  verbs:
  - place
  - grasp
  hands:
  - right
  - left
- prompt: I'd like you to lay the hammer down right-handed and after that hold it out for someone right-handed.
  canonical: Place the hammer with right hand, then hand it over with right hand.
  object: hammer
  verbs:
  - place
  - hand over
  hands:
  - right
  - right
- prompt: Go for the laptop using just the right and after that spin it with your right one, a few times.
  canonical: Approach the laptop with right hand, then rotate it with right hand.
  object: laptop
  verbs:
  - approach
  - rotate
  hands:
  - right
  - right
- prompt: Carefully, get a firm hold on the laptop left-handed and after that left-handed, give it away.
  canonical: Grasp the laptop with left hand, then hand it over with left hand.
  object: laptop
  verbs:
  - grasp
  - hand over
  hands:
  - left
  - left
- prompt: Can you give the laptop away with your two hands, followed by unfold it using just the right
    for me?
  canonical: Hand over the laptop with both hands, then open it with right hand.
  object: laptop
  verbs:
  - hand over
  - open
  hands:
  - both
  - right
- prompt: Can you using just the left, raise the laptop for me?
  canonical: Lift the laptop with left hand.
  object: laptop
  verbs:
  - lift
  hands:
  - left
- prompt: Go ahead and using your left, drag the laptop across the table, followed by grip it with the
    left palm.
  canonical: Move the laptop with left hand, then grasp it with left hand.
  object: laptop
  verbs:
  - move
  - grasp
  hands:
  - left
  - left
- prompt: Shift the laptop to a new spot right-handed, followed by with the left palm, twist it.
  canonical: Move the laptop with right hand, then rotate it with left hand.
  object: laptop
  verbs:
  - move
  - rotate
  hands:
  - right
  - left
- prompt: Crack the laptop ajar with your right one and afterwards left-handed, get a firm hold on it,
    slowly.
  canonical: Open the laptop with right hand, then grasp it with left hand.
  object: laptop
  verbs:
  - open
  - grasp
  hands:
  - right
  - left
- prompt: Can you put the laptop back on the table with the left palm and after that hold it out for someone
    with the right palm for me?
  canonical: Place the laptop with left hand, then hand it over with right hand.
  object: laptop
  verbs:
  - place
  - hand over
  hands:
  - left
  - right
- prompt: Now lay the laptop down using just the right and later bring it up off the table using your
    left.
  canonical: Place the laptop with right hand, then lift it with left hand.
  object: laptop
  verbs:
  - place
  - lift
  hands:
  - right
  - left
- prompt: 'Your job: reach for the mug left-handed and after that with your left one, bring it up off
    the table.'
  canonical: Approach the mug with left hand, then lift it with left hand.
  object: mug
  verbs:
  - approach
  - lift
  hands:
  - left
  - left
- prompt: 'Your job: reach for the mug using your right, next set it down with the right palm.'
  canonical: Approach the mug with right hand, then place it with right hand.
  object: mug
  verbs:
  - approach
  - place
  hands:
  - right
  - right
- prompt: Slowly, with the right palm, hold the mug out for someone and afterwards with the left palm,
    give it away.
  canonical: Hand over the mug with right hand, then hand it over with left hand.
  object: mug
  verbs:
  - hand over
  - hand over
  hands:
  - right
  - left
- prompt: I'd like you to hold the mug out for someone using just the right and afterwards hold it out
    for someone using your right.
  canonical: Hand over the mug with right hand, then hand it over with right hand.
  object: mug
  verbs:
  - hand over
  - hand over
  hands:
  - right
  - right
- prompt: Hey robot, pick the mug up using your right and later wiggle it back and forth using your right.
  canonical: Lift the mug with right hand, then shake it with right hand.
  object: mug
  verbs:
  - lift
  - shake
  hands:
  - right
  - right
- prompt: Could you set the mug down using your left, followed by grab it using just the right?
  canonical: Place the mug with left hand, then grasp it with right hand.
  object: mug
  verbs:
  - place
  - grasp
  hands:
  - left
  - right
- prompt: Go ahead and set the mug down using your right, followed by seize it with the left palm.
  canonical: Place the mug with right hand, then grasp it with left hand.
  object: mug
  verbs:
  - place
  - grasp
  hands:
  - right
  - left
- prompt: I'd like you to using just the right, twist the mug and afterwards with the left palm, pick
    it up.
  canonical: Rotate the mug with right hand, then lift it with left hand.
  object: mug
  verbs:
  - rotate
  - lift
  hands:
  - right
  - left
- prompt: 'Your job: twist the mug with the right palm and after that with the right palm, raise it.'
  canonical: Rotate the mug with right hand, then lift it with right hand.
  object: mug
  verbs:
  - rotate
  - lift
  hands:
  - right
  - right
- prompt: Gently, using your right, spin the mug and afterwards lower it onto the table using your right.
  canonical: Rotate the mug with right hand, then place it with right hand.
  object: mug
  verbs:
  - rotate
  - place
  hands:
  - right
  - right
- prompt: Go ahead and using just the left, extend your hand toward the pan, next using just the left,
    lower it onto the table.
  canonical: Approach the pan with left hand, then place it with left hand.
  object: pan
  verbs:
  - approach
  - place
  hands:
  - left
  - left
- prompt: With both of your hands, seize the pan, please.
  canonical: Grasp the pan with both hands.
  object: pan
  verbs:
  - grasp
  hands:
  - both
- prompt: I'd like you to present the pan with the left palm and afterwards right-handed, spin it.
  canonical: Hand over the pan with left hand, then rotate it with right hand.
  object: pan
  verbs:
  - hand over
  - rotate
  hands:
  - left
  - right
- prompt: With your right one, pick the pan up, followed by lower it onto the table with your two hands.
  canonical: Lift the pan with right hand, then place it with both hands.
  object: pan
  verbs:
  - lift
  - place
  hands:
  - right
  - both
- prompt: Slide the pan over with your left one, followed by using just the left, turn it around.
  canonical: Move the pan with left hand, then rotate it with left hand.
  object: pan
  verbs:
  - move
  - rotate
  hands:
  - left
  - left
- prompt: Using just the right, carry the pan somewhere else and after that reach toward it using just
    the left.
  canonical: Move the pan with right hand, then approach it with left hand.
  object: pan
  verbs:
  - move
  - approach
  hands:
  - right
  - left
- prompt: 'Your job: relocate the pan using just the right, next using your left, spin it.'
  canonical: Move the pan with right hand, then rotate it with left hand.
  object: pan
  verbs:
  - move
  - rotate
  hands:
  - right
  - left
- prompt: Could you right-handed, put the pan back on the table, followed by right-handed, swivel it?
  canonical: Place the pan with right hand, then rotate it with right hand.
  object: pan
  verbs:
  - place
  - rotate
  hands:
  - right
  - right
- prompt: Could you turn the pan with your left one and afterwards set it down left-handed?
  canonical: Rotate the pan with left hand, then place it with left hand.
  object: pan
  verbs:
  - rotate
  - place
  hands:
  - left
  - left
- prompt: Quickly, grip the phone using your left and later with the left palm, present it.
  canonical: Grasp the phone with left hand, then hand it over with left hand.
  object: phone
  verbs:
  - grasp
  - hand over
  hands:
  - left
  - left
- prompt: Hey robot, with both of your hands, present the phone and after that using just the left, pick
    it up.
  canonical: Hand over the phone with both hands, then lift it with left hand.
  object: phone
  verbs:
  - hand over
  - lift
  hands:
  - both
  - left
- prompt: Gently, offer the phone to someone with the right palm and afterwards with the right palm, reach
    toward it.
  canonical: Hand over the phone with right hand, then approach it with right hand.
  object: phone
  verbs:
  - hand over
  - approach
  hands:
  - right
  - right
- prompt: Can you right-handed, offer the phone to someone and after that right-handed, get a firm hold
    on it for me?
  canonical: Hand over the phone with right hand, then grasp it with right hand.
  object: phone
  verbs:
  - hand over
  - grasp
  hands:
  - right
  - right
- prompt: Quickly, using a pair of hands, elevate the phone, next twist it using a pair of hands.
  canonical: Lift the phone with both hands, then rotate it with both hands.
  object: phone
  verbs:
  - lift
  - rotate
  hands:
  - both
  - both
- prompt: 'Your job: slide the phone over using both palms and afterwards shift it to a new spot using
    your right.'
  canonical: Move the phone with both hands, then move it with right hand.
  object: phone
  verbs:
  - move
  - move
  hands:
  - both
  - right
- prompt: With both of your hands, reach toward the plate and afterwards lower it onto the table using
    both palms, quickly.
  canonical: Approach the plate with both hands, then place it with both hands.
  object: plate
  verbs:
  - approach
  - place
  hands:
  - both
  - both
- prompt: Grip the plate using a pair of hands.
  canonical: Grasp the plate with both hands.
  object: plate
  verbs:
  - grasp
  hands:
  - both
- prompt: Can you using just the left, get a firm hold on the plate for me?
  canonical: Grasp the plate with left hand.
  object: plate
  verbs:
  - grasp
  hands:
  - left
- prompt: Can you using just the right, grab the plate and later twist it using just the right for me?
  canonical: Grasp the plate with right hand, then rotate it with right hand.
  object: plate
  verbs:
  - grasp
  - rotate
  hands:
  - right
  - right
- prompt: 'Your job: with both of your hands, offer the plate to someone.'
  canonical: Hand over the plate with both hands.
  object: plate
  verbs:
  - hand over
  hands:
  - both
- prompt: Hey robot, with both of your hands, hold the plate out for someone, next hold it out for someone
    with your right one.
  canonical: Hand over the plate with both hands, then hand it over with right hand.
  object: plate
  verbs:
  - hand over
  - hand over
  hands:
  - both
  - right
- prompt: Hold the plate out for someone with your left one and afterwards slide it over using your left.
  canonical: Hand over the plate with left hand, then move it with left hand.
  object: plate
  verbs:
  - hand over
  - move
  hands:
  - left
  - left
- prompt: Hoist the plate using just the left, next study it closely with the left palm, a few times.
  canonical: Lift the plate with left hand, then inspect it with left hand.
  object: plate
  verbs:
  - lift
  - inspect
  hands:
  - left
  - left
- prompt: Can you with the left palm, bring the plate up off the table, followed by rattle it using just
    the left for me?
  canonical: Lift the plate with left hand, then shake it with left hand.
  object: plate
  verbs:
  - lift
  - shake
  hands:
  - left
  - left
- prompt: Could you bring the plate up off the table with your right one, followed by with the right palm,
    rattle it?
  canonical: Lift the plate with right hand, then shake it with right hand.
  object: plate
  verbs:
  - lift
  - shake
  hands:
  - right
  - right
- prompt: Go ahead and lay the plate down using just the left and after that go for it with your left
    one.
  canonical: Place the plate with left hand, then approach it with left hand.
  object: plate
  verbs:
  - place
  - approach
  hands:
  - left
  - left
- prompt: Hey robot, lay the plate down with the right palm, next using your left, raise it.
  canonical: Place the plate with right hand, then lift it with left hand.
  object: plate
  verbs:
  - place
  - lift
  hands:
  - right
  - left
- prompt: 'Your job: turn the plate around right-handed and later with the left palm, take hold of it.'
  canonical: Rotate the plate with right hand, then grasp it with left hand.
  object: plate
  verbs:
  - rotate
  - grasp
  hands:
  - right
  - left
- prompt: Twist the plate right-handed and later using a pair of hands, lay it down.
  canonical: Rotate the plate with right hand, then place it with both hands.
  object: plate
  verbs:
  - rotate
  - place
  hands:
  - right
  - both
