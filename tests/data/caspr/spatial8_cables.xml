<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE cables [
  <!ATTLIST cable_set id ID #REQUIRED>
]>

<cables default_cable_set="com_ref">
  <cable_set id="com_ref">
    <cable_ideal name="cable 1" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-4.0 -3.0 5.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.66 -0.105 -0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 2" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>4.0 -3.0 5.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.64 -0.105 -0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 3" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>4.0 3.0 5.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.64 0.145 -0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 4" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-4.0 3.0 5.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.66 0.145 -0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 5" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-4.0 -3.0 1.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.76 -0.08 0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 6" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>4.0 -3.0 1.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.74 -0.08 0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 7" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>4.0 3.0 1.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.74 0.12 0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 8" attachment_reference="com">
      <properties>
        <force_min>0.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-4.0 3.0 1.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.76 0.12 0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
  </cable_set>
  <cable_set id="joint_ref">
    <cable_ideal name="cable 1" attachment_reference="joint">
      <properties>
        <force_min>1.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-4.0 -3.0 5.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.65 -0.125 0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 2" attachment_reference="joint">
      <properties>
        <force_min>1.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>4.0 -3.0 5.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.65 -0.125 0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 3" attachment_reference="joint">
      <properties>
        <force_min>1.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>4.0 3.0 5.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.65 0.125 0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 4" attachment_reference="joint">
      <properties>
        <force_min>1.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-4.0 3.0 5.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.65 0.125 0.25</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 5" attachment_reference="joint">
      <properties>
        <force_min>1.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-4.0 -3.0 1.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.75 -0.1 0.75</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 6" attachment_reference="joint">
      <properties>
        <force_min>1.0</force_min>
        <force_max>150</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>4.0 -3.0 1.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.75 -0.1 0.75</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 7" attachment_reference="joint">
      <properties>
        <force_min>1.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>4.0 3.0 1.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>0.75 0.1 0.75</location>
        </attachment>
      </attachments>
    </cable_ideal>
    <cable_ideal name="cable 8" attachment_reference="joint">
      <properties>
        <force_min>1.0</force_min>
        <force_max>200</force_max>
      </properties>
      <attachments>
        <attachment>
          <link>0</link>
          <location>-4.0 3.0 1.0</location>
        </attachment>
        <attachment>
          <link>1</link>
          <location>-0.75 0.1 0.75</location>
        </attachment>
      </attachments>
    </cable_ideal>
  </cable_set>
</cables>
